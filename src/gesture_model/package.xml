<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gesture_model</name>
  <version>0.1.0</version>
  <description>Gesture data (BVH+WAV corpora, gesture-phase segmentation, the five motion parameters) and the HMM/CRF models of Levine (2009), chapters 2, 3, 5 and 6, with a node that predicts motion-parameter horizons.</description>
  <maintainer email="maintainers@gesture-robotics.org">Gesture pipeline maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>gesture_interfaces</depend>
  <depend>gesture_ros</depend>
  <depend>prosody_audio</depend>
  <depend>gesture_motion</depend>
  <depend>std_msgs</depend>
  <exec_depend>python3-crfsuite-pip</exec_depend>
  <exec_depend>python3-hmmlearn-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>python3-soundfile</exec_depend>
  <exec_depend>python3-threadpoolctl-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
