<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gesture_motion</name>
  <version>0.1.0</version>
  <description>Motion data shared by the planner, the model and the simulator, ROS-free (the report's chapters 2-3): BVH motion capture, skeleton maps and forward kinematics, gesture-phase segmentation and the five motion parameters; the character (URDF, acceleration limits and rest pose, installed to share/gesture_motion/urdf from the repository's urdf/ and found through the ament index), URDF joint limits (position, velocity, effort, acceleration from joint_limits.yaml) and the limits filter that keeps every setpoint within them.</description>
  <maintainer email="maintainers@gesture-robotics.org">Gesture pipeline maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <!-- self_collision: the character's collision shapes in MuJoCo -->
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
