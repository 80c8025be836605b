# ros2_control for the character (urdf/gesture_humanoid.urdf): a controller_manager with a
# joint_state_broadcaster and one joint_trajectory_controller (JTC) that takes the planner's stream
# (motion_planner, joint_map "character": all 20 revolute joints in every message). Written for ROS 2
# Kilted (ros2_controllers kilted branch); every parameter below also exists on Jazzy. Load it with the
# <ros2_control> block of urdf/gesture_humanoid.ros2_control.xacro:
#   ros2 run controller_manager ros2_control_node --ros-args --params-file config/controllers/gesture_arm_controllers.yaml
#   ros2 run controller_manager spawner joint_state_broadcaster gesture_trajectory_controller
# and remap the planner's output: motion_planner ... -r joint_trajectory:=/gesture_trajectory_controller/joint_trajectory
# (output_mode "action": -r follow_joint_trajectory:=/gesture_trajectory_controller/follow_joint_trajectory,
# and control_msgs' action type, see README "what a real-arm user must configure").
# Another robot (joint_map "arm6" or your own joint-map YAML): list that map's joints under joints and
# constraints (arm6: shoulder_pitch, shoulder_roll, shoulder_yaw, elbow, wrist_pitch, wrist_roll, with the
# accelerations of src/motion_planner/motion_planner/data/arm6_limits.yaml as max_deceleration_on_cancel).
# test/motion_planner/test_controller_config.py checks these joints against the URDF and the planner's
# joint map, and that the JTC parameters the conformance checker reads are the ones below.
controller_manager:
  ros__parameters:
    # Hz. The planner streams one point every 10 ms (stream_rate_hz 100) and the simulator's servos run
    # at 100 Hz; JTC samples its spline between points, so a real arm may run faster (its driver's rate)
    # but not slower than the points come.
    update_rate: 100
    # /joint_states with position and velocity of every joint (its defaults): the planner starts from,
    # and follows, the measured state
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    gesture_trajectory_controller:
      type: joint_trajectory_controller/JointTrajectoryController

gesture_trajectory_controller:
  ros__parameters:
    joints:
      - abdomen_x
      - abdomen_y
      - abdomen_z
      - neck_x
      - neck_y
      - neck_z
      - left_shoulder_x
      - left_shoulder_y
      - left_shoulder_z
      - left_elbow
      - left_wrist_x
      - left_wrist_y
      - left_wrist_z
      - right_shoulder_x
      - right_shoulder_y
      - right_shoulder_z
      - right_elbow
      - right_wrist_x
      - right_wrist_y
      - right_wrist_z
    # position setpoint + velocity feed-forward, as the planner's points carry both (with a position
    # interface present JTC uses no PID, so no gains are needed); the same pair the simulator's servos take
    command_interfaces: [position, velocity]
    # velocity is needed by decelerate_on_cancel and by the stopped_velocity_tolerance check below
    state_interfaces: [position, velocity]
    # JTC's defaults, kept on purpose (motion_planner.jtc_conformance checks the stream against them):
    # every message names all 20 joints, so a message missing one is a planner bug and must be rejected;
    allow_partial_joints_goal: false
    # every message ends with a braking tail at rest, so a message ending at speed is a planner bug;
    allow_nonzero_velocity_at_trajectory_end: false
    # every point carries positions.
    allow_integration_in_goal_trajectories: false
    # the stream is one reference sent as overlapping messages (each replaces the future from its
    # stamp): a new message must continue from the last command, not restart from the measured state
    # every 10 ms (which would pull the setpoint back onto a lagging arm at each message). The planner
    # closes the loop itself, re-planning from /joint_states when the arm is off the plan. With this on,
    # JTC reads the command interfaces at activation: the hardware must start them at NaN or the state.
    interpolate_from_desired_state: true
    # cubic splines through position + velocity points: continuous velocity between the 10 ms points
    interpolation_method: splines
    # not set: open_loop_control (deprecated on Jazzy, where its default false is what this stream needs;
    # removed on Kilted: interpolate_from_desired_state replaces it) and state_publish_rate (removed
    # long ago: ~/controller_state is published at update_rate).
    # FollowJointTrajectory feedback is sent from this timer (Hz): every 2nd point of the stream is
    # enough to watch it; the planner's closed loop reads /joint_states, not the feedback.
    action_monitor_rate: 50.0
    # after the last point of the last message (the stream stopped: planner killed, network lost) JTC
    # switches to an active hold after this long (s). The braking tail has already brought the arm to
    # rest by then; must exceed constraints.goal_time or JTC ignores it.
    cmd_timeout: 0.5
    constraints:
      # rad/s: an action goal has ended when every joint is slower than this; a real arm's encoder-
      # difference velocity is noisy at JTC's default 0.01 rad/s, and 0.05 is still at rest for gestures
      # whose velocity limits are 3-10 rad/s
      stopped_velocity_tolerance: 0.05
      # s: an action goal whose joints are not stopped this long after its last point aborts
      # (GOAL_TOLERANCE_VIOLATED) and the arm decelerates to a hold; 0 (JTC's default) waits forever
      goal_time: 0.25
      # on a cancel, a preempted or aborted goal or a path-tolerance violation, brake every joint at
      # max_deceleration_on_cancel (below: the URDF acceleration limits of urdf/gesture_humanoid_limits.yaml)
      # instead of holding the current position, which on a position interface is an instant stop
      decelerate_on_cancel: true
      # per joint: trajectory (path) and goal position tolerances stay 0 (not enforced): the planner
      # re-plans from the measured state long before a path tolerance would make JTC hold; a real arm
      # may set a large trajectory tolerance (e.g. 0.3 rad) as a last line, above the planner's own.
      abdomen_x: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 15.0}
      abdomen_y: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 15.0}
      abdomen_z: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 15.0}
      neck_x: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 30.0}
      neck_y: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 30.0}
      neck_z: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 30.0}
      left_shoulder_x: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 40.0}
      left_shoulder_y: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 40.0}
      left_shoulder_z: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 40.0}
      left_elbow: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 60.0}
      left_wrist_x: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 80.0}
      left_wrist_y: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 80.0}
      left_wrist_z: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 80.0}
      right_shoulder_x: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 40.0}
      right_shoulder_y: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 40.0}
      right_shoulder_z: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 40.0}
      right_elbow: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 60.0}
      right_wrist_x: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 80.0}
      right_wrist_y: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 80.0}
      right_wrist_z: {trajectory: 0.0, goal: 0.0, max_deceleration_on_cancel: 80.0}
