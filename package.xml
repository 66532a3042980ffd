<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tps_lab</name>
  <version>0.1.0</version>
  <description>
    Thrust-propelled-system (TPS) controllers and multi-agent attitude synchronization for
    quadrotors, slung loads and aerial manipulators, with mocap ingestion, a MAVLink bridge
    to ArduPilot, a software-in-the-loop plant, bag recording and flight reports.
  </description>
  <maintainer email="tps_lab@example.org">tps_lab maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- No <buildtool_depend>: ament_python is a build type (see <export>), not a package;
       rosdep would find no key for it. colcon-ros builds it with setuptools. -->

  <!-- ROS interfaces: only common_interfaces, no custom messages (see DESIGN.md) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <!-- Python libraries, by their rosdep keys (ros/rosdistro rosdep/python.yaml):
       python3-numpy          Debian/Ubuntu package python3-numpy
       python3-pymavlink-pip  pip package pymavlink (there is no python3-pymavlink key)
       python3-rosbags-pip    pip package rosbags (no distro package)
       For a pip-only install the same libraries come from requirements.txt. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pymavlink-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
