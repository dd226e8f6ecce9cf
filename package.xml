<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dpm_ros</name>
  <version>0.1.0</version>
  <description>Deep Pacejka Model (physics-embedded neural vehicle model) and risk-aware Smooth MPPI
    control under unknown road friction, as a ROS 2 node graph: vehicle simulator, PI low-level
    speed controller, DPM estimator, SMPPI controller, MCAP recording and replay.</description>
  <maintainer email="dpm_ros@example.com">dpm_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- launch/*.launch.py and `ros2 launch dpm_ros ...` -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- Python libraries: rosdep keys of rosdistro's rosdep/python.yaml.  python3-torch installs the
       distribution's torch (apt python3-torch); the tested version is the pip wheel torch==2.13.0
       (setup.py, README: "pip install torch==2.13.0", the CPU wheel).  python3-numba resolves on
       Debian/Ubuntu only.  mcap-ros2-support is a pip key on every platform (no distro package)
       and brings the `mcap` library (with zstandard and lz4), which have no keys of their own. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
