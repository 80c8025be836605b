<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gesture_bag</name>
  <version>0.1.0</version>
  <description>Rosbag2 (MCAP) recording and timed replay of the gesture pipeline's topics without the
    ros2 bag CLI (through the rosbags library), and evaluation of the model by bag replay.</description>
  <maintainer email="maintainers@gesture-robotics.org">Gesture pipeline maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>sensor_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>gesture_interfaces</depend>
  <depend>gesture_ros</depend>
  <depend>prosody_audio</depend>
  <depend>gesture_model</depend>
  <depend>gesture_motion</depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
