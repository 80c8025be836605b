<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>prosody_audio</name>
  <version>0.1.0</version>
  <description>Speech prosody for gesture: Boersma (1993) autocorrelation pitch, Gaussian-window intensity, progressive syllable segmentation (Levine 2009, chapter 4) and a node that publishes one prosody message per syllable from a file, a microphone or an audio topic.</description>
  <maintainer email="maintainers@gesture-robotics.org">Gesture pipeline maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>gesture_interfaces</depend>
  <depend>gesture_ros</depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-praat-parselmouth-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sounddevice-pip</exec_depend>
  <exec_depend>python3-soundfile</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
