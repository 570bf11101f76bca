<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>orthosis_ntsm</name>
  <version>0.1.0</version>
  <description>
    Nonsingular terminal sliding mode (NTSM) control of an actuated knee orthosis:
    a ROS-free control core, a simulated orthosis with its wearer, ROS 2 nodes and tools.
  </description>
  <maintainer email="orthosis_ntsm@example.com">The orthosis_ntsm authors</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags (bag recorder, player, scorer) and mcap (recovery of truncated bags) have
       no rosdep key: they come from PyPI, see requirements.txt (pip install rosbags mcap). -->

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
