# Safety settings of the motion_planner for a REAL arm, layered over the defaults:
#   motion_planner_node --ros-args --params-file config/motion_planner.yaml \
#       --params-file config/motion_planner_real_arm.yaml -p urdf_path:=ARM.urdf -p limits_path:=ARM_limits.yaml \
#       -p joint_map:=arm6 -r joint_trajectory:=/arm_controller/joint_trajectory
# (the controller side: config/controllers/). Every value is explained in config/motion_planner.yaml.
motion_planner:
  ros__parameters:
    # hold still after every start until an operator (or the safety PLC bridge) publishes e-stop false
    require_estop_release: true
    # a latched e-stop survives a planner crash or restart (JSON {"estop": true}); "~" expands
    estop_state_path: "~/.ros/motion_planner_estop.json"
    # an enabling device / teleoperation heartbeat: std_msgs/Bool true on "deadman" at >= 10 Hz
    deadman_timeout_s: 0.2
    # margins for the controller's tracking: plan with 80 % of the URDF velocity and acceleration
    # (every point is still checked against the full limits before it is sent)
    velocity_scale: 0.8
    acceleration_scale: 0.8
    # the controller must never run out of points on a busy computer: 0.3 s of plan per message
    lookahead_s: 0.3
