<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>adaptive_regulator</name>
  <version>0.2.0</version>
  <description>
    Adaptive task-space regulation of amplitude-limited robot manipulators with
    uncertain kinematics and dynamics (W. E. Dixon, IEEE TAC 2007): a controller
    node, a PyBullet plant node and a rosbag2 recorder.
  </description>
  <maintainer email="dev@adaptive-regulator.invalid">adaptive_regulator developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- pip dependencies, with no rosdep key named here (an unknown key would make
       `rosdep install` fail): pybullet==3.2.7, rosbags==0.11.9 and yourdfpy==0.0.60,
       pinned in requirements.txt; `pip install pybullet==3.2.7 rosbags==0.11.9
       yourdfpy==0.0.60` on a ROS install. -->

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
