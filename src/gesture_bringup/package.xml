<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gesture_bringup</name>
  <version>0.1.0</version>
  <description>Starts the gesture pipeline: the launch files (ros2 launch gesture_bringup demo.launch.py), every node's parameter file, the node graph they are built from (config/graph.yaml) with its pip-environment launcher run_graph. The character files are installed by gesture_motion.</description>
  <maintainer email="maintainers@gesture-robotics.org">Gesture pipeline maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-soundfile</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>gesture_interfaces</exec_depend>
  <!-- the nodes it launches -->
  <exec_depend>prosody_audio</exec_depend>
  <exec_depend>gesture_model</exec_depend>
  <exec_depend>motion_planner</exec_depend>
  <exec_depend>gesture_sim</exec_depend>
  <exec_depend>gesture_bag</exec_depend>
  <!-- gesture-compare poses the character and retargets motion -->
  <exec_depend>gesture_motion</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
