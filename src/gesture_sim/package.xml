<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gesture_sim</name>
  <version>0.1.0</version>
  <description>MuJoCo simulation of the project's upper-body humanoid: position servos that follow trajectory_msgs/JointTrajectory, /joint_states at 100 Hz or more, /clock, MP4 and PNG output.</description>
  <maintainer email="maintainers@gesture-robotics.org">Gesture pipeline maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>std_srvs</depend>
  <depend>sensor_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>gesture_interfaces</depend>
  <depend>gesture_ros</depend>
  <depend>gesture_motion</depend>
  <exec_depend>python3-imageio</exec_depend>
  <exec_depend>python3-imageio-ffmpeg-pip</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
