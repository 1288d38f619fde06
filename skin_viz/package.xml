<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>skin_viz</name>
  <version>0.1.0</version>
  <description>The stack's shape live: MarkerArray and tip poses for RViz and Foxglove, a Rerun browser view (rerun-sdk from PyPI), and bag to .rrd conversion.</description>
  <maintainer email="skin-stack@example.org">skin stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>skin_interfaces</exec_depend>
  <exec_depend>skin_model</exec_depend>
  <exec_depend>skin_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- The live Foxglove server (foxglove:=true), from PyPI, pinned in requirements.txt. -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
