<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>skin_ros</name>
  <version>0.1.0</version>
  <description>The shared rclpy layer of the skin stack: node runner, parameter tables, labelled arrays, QoS profiles, diagnostics, segment context and the actuation client.</description>
  <maintainer email="skin-stack@example.org">skin stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>skin_interfaces</exec_depend>
  <exec_depend>skin_model</exec_depend>
  <!-- ros2msg schemas of installed types (definitions): rosbags from PyPI, a rosdep pip key. -->
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
