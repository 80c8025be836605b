<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gesture_ros</name>
  <version>0.1.0</version>
  <description>What every node of the gesture pipeline shares: parameters declared from one typed table (descriptors with ranges, choices, read-only flags; checked at start and on every set; unknown names warned about), --help, the node main (init, spin, clean shutdown, exit status), ROS time conversions and throttled warnings.</description>
  <maintainer email="maintainers@gesture-robotics.org">Gesture pipeline maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>rcl_interfaces</depend>
  <depend>builtin_interfaces</depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
