<?xml version="1.0"?>
<!--
  ros2_control block of the character (urdf/gesture_humanoid.urdf) for config/controllers/gesture_arm_controllers.yaml:
  the 20 revolute joints, each with the command interfaces the joint_trajectory_controller writes
  (position + velocity feed-forward) and the state interfaces it and the planner read (position, velocity).
  Command limits are the URDF <limit> values; initial values are the rest pose (urdf/gesture_humanoid_rest_pose.yaml),
  where the simulator starts too. test/motion_planner/test_controller_config.py checks all of that.

  Use: paste the <ros2_control> element into the <robot> of gesture_humanoid.urdf, or from a xacro
  <xacro:include filename="gesture_humanoid.ros2_control.xacro"/> (this file uses no xacro syntax: it is plain
  XML and inserts the one element). Hardware:
  - mock_components/GenericSystem (below): mirrors commands to states, no dynamics; runs the controller stack,
    the planner and the conformance of its messages without a simulator. calculate_dynamics false: the position
    state is the position command (the velocity state the velocity command), an ideal arm.
  - MuJoCo: a mujoco_ros2_control bridge (e.g. moveit/mujoco_ros2_control, plugin MujocoSystem; the plugin name
    and its parameters differ between the bridges) replaces the <plugin> and loads this URDF into MuJoCo with its
    own actuators; the joints and interfaces stay as they are. This project's simulator (gesture_sim) is not a
    ros2_control hardware interface: it takes the stream on /joint_trajectory itself.
  - A real arm: its vendor's hardware interface plugin, with these joints and interfaces (README, "what a
    real-arm user must configure").
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="gesture_humanoid">
  <ros2_control name="GestureHumanoidSystem" type="system">
    <hardware>
      <plugin>mock_components/GenericSystem</plugin>
      <param name="calculate_dynamics">false</param>
    </hardware>
    <joint name="abdomen_x">
      <command_interface name="position">
        <param name="min">-0.5</param>
        <param name="max">0.5</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-3</param>
        <param name="max">3</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="abdomen_y">
      <command_interface name="position">
        <param name="min">-0.4</param>
        <param name="max">0.8</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-3</param>
        <param name="max">3</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="abdomen_z">
      <command_interface name="position">
        <param name="min">-0.7</param>
        <param name="max">0.7</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-3</param>
        <param name="max">3</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="neck_x">
      <command_interface name="position">
        <param name="min">-0.6</param>
        <param name="max">0.6</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-5</param>
        <param name="max">5</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="neck_y">
      <command_interface name="position">
        <param name="min">-0.7</param>
        <param name="max">0.9</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-5</param>
        <param name="max">5</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="neck_z">
      <command_interface name="position">
        <param name="min">-1.2</param>
        <param name="max">1.2</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-5</param>
        <param name="max">5</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="left_shoulder_x">
      <command_interface name="position">
        <param name="min">-1.7</param>
        <param name="max">1.6</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-6</param>
        <param name="max">6</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">-1.4</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="left_shoulder_y">
      <command_interface name="position">
        <param name="min">-1.5</param>
        <param name="max">1.5</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-6</param>
        <param name="max">6</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="left_shoulder_z">
      <command_interface name="position">
        <param name="min">-2.2</param>
        <param name="max">0.8</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-6</param>
        <param name="max">6</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">-0.1</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="left_elbow">
      <command_interface name="position">
        <param name="min">0</param>
        <param name="max">2.5</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-8</param>
        <param name="max">8</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.25</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="left_wrist_x">
      <command_interface name="position">
        <param name="min">-1.1</param>
        <param name="max">1.1</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-10</param>
        <param name="max">10</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="left_wrist_y">
      <command_interface name="position">
        <param name="min">-1.3</param>
        <param name="max">1.3</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-10</param>
        <param name="max">10</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="left_wrist_z">
      <command_interface name="position">
        <param name="min">-0.5</param>
        <param name="max">0.5</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-10</param>
        <param name="max">10</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="right_shoulder_x">
      <command_interface name="position">
        <param name="min">-1.6</param>
        <param name="max">1.7</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-6</param>
        <param name="max">6</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">1.4</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="right_shoulder_y">
      <command_interface name="position">
        <param name="min">-1.5</param>
        <param name="max">1.5</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-6</param>
        <param name="max">6</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="right_shoulder_z">
      <command_interface name="position">
        <param name="min">-0.8</param>
        <param name="max">2.2</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-6</param>
        <param name="max">6</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.1</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="right_elbow">
      <command_interface name="position">
        <param name="min">0</param>
        <param name="max">2.5</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-8</param>
        <param name="max">8</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.25</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="right_wrist_x">
      <command_interface name="position">
        <param name="min">-1.1</param>
        <param name="max">1.1</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-10</param>
        <param name="max">10</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="right_wrist_y">
      <command_interface name="position">
        <param name="min">-1.3</param>
        <param name="max">1.3</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-10</param>
        <param name="max">10</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="right_wrist_z">
      <command_interface name="position">
        <param name="min">-0.5</param>
        <param name="max">0.5</param>
      </command_interface>
      <command_interface name="velocity">
        <param name="min">-10</param>
        <param name="max">10</param>
      </command_interface>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
    </joint>
  </ros2_control>
</robot>
