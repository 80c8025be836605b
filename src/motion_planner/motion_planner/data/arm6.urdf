<?xml version="1.0"?>
<!-- Generic 6-DoF arm for motion_planner's arm6 joint map: shoulder pitch/roll/yaw,
     elbow, wrist pitch/roll; zero pose = arm stretched along -y (a right arm in T-pose). -->
<robot name="arm6">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0279167" ixy="0" ixz="0" iyy="0.0279167" iyz="0" izz="0.0279167"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
    </visual>
  </link>
  <link name="shoulder_pitch_link">
    <inertial>
      <origin xyz="0 -0.020 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000106667" ixy="0" ixz="0" iyy="0.00016" iyz="0" izz="0.000106667"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.020 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.04" length="0.04"/></geometry>
    </visual>
  </link>
  <link name="shoulder_roll_link">
    <inertial>
      <origin xyz="0 -0.020 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000106667" ixy="0" ixz="0" iyy="0.00016" iyz="0" izz="0.000106667"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.020 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.04" length="0.04"/></geometry>
    </visual>
  </link>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0 -0.150 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.01185" ixy="0" ixz="0" iyy="0.0012" iyz="0" izz="0.01185"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.150 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.04" length="0.3"/></geometry>
    </visual>
  </link>
  <link name="forearm_link">
    <inertial>
      <origin xyz="0 -0.130 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00593958" ixy="0" ixz="0" iyy="0.0006125" iyz="0" izz="0.00593958"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.130 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.035" length="0.26"/></geometry>
    </visual>
  </link>
  <link name="wrist_link">
    <inertial>
      <origin xyz="0 -0.015 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="3e-05" ixy="0" ixz="0" iyy="4.5e-05" iyz="0" izz="3e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.015 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.03" length="0.03"/></geometry>
    </visual>
  </link>
  <link name="hand_link">
    <inertial>
      <origin xyz="0 -0.050 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000423333" ixy="0" ixz="0" iyy="0.00018" iyz="0" izz="0.000423333"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.050 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.03" length="0.1"/></geometry>
    </visual>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_pitch_link"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="2.2" velocity="3.0" effort="40"/>
  </joint>
  <joint name="shoulder_roll" type="revolute">
    <parent link="shoulder_pitch_link"/>
    <child link="shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.6" upper="1.7" velocity="3.0" effort="40"/>
  </joint>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="shoulder_roll_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" velocity="3.5" effort="20"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.30 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="2.5" velocity="4.0" effort="20"/>
  </joint>
  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_link"/>
    <origin xyz="0 -0.26 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.1" upper="1.1" velocity="5.0" effort="5"/>
  </joint>
  <joint name="wrist_roll" type="revolute">
    <parent link="wrist_link"/>
    <child link="hand_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.3" upper="1.3" velocity="5.0" effort="5"/>
  </joint>
</robot>
