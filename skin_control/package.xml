<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>skin_control</name>
  <version>0.1.0</version>
  <description>Feedforward, PD and combined curvature control of skin-driven segments and stacks: the controller and reference nodes.</description>
  <maintainer email="skin-stack@example.org">skin stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>skin_interfaces</exec_depend>
  <exec_depend>skin_model</exec_depend>
  <exec_depend>skin_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
