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

  <!-- Every ROS package that the code imports (grep -rhE "^\s*(from|import) "), and
       what the launch file starts by default. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <!-- new_config: a .xacro input (on the pip route from PyPI, requirements.txt). -->
  <exec_depend>xacro</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <!-- Started by the launch file only when asked: rviz2 (rviz:=true) and ros2 bag
       (record:=true, package rosbag2); not required. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- pip dependencies, with no rosdep key named here (an unknown key would make
       `rosdep install` fail); the versions are those pinned in requirements.txt.
       What each command needs besides the keys above (docs/deployment.md, "ROS route"):
         controller                    rosbags; yourdfpy for model 'urdf'; pybullet only
                                       for a 'pybullet_data/...' urdf_path
         sim, demo, soak               pybullet, rosbags (+ yourdfpy for a URDF arm)
         record, bag_recover           rosbags
         analyze                       rosbags, pybullet
         reference, bound, compare     none (yourdfpy for a URDF arm)
         montecarlo                    numba, llvmlite
         tune, verdict                 numba, llvmlite, optuna, cmaes, pybullet
                                       (+ dask, distributed for a Dask scheduler)
         bench                         numba, llvmlite, pybullet, rosbags (+ py-spy)
         view, demo with its view     foxglove-sdk, rosbags, yourdfpy
       All of them: pip install pybullet==3.2.7 rosbags==0.11.9 yourdfpy==0.0.60
       numba==0.68.1 llvmlite==0.50.0 optuna==5.0.0 cmaes==0.13.1 dask==2026.8.0
       distributed==2026.8.0 foxglove-sdk==0.30.3 -->

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
