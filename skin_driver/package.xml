<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>skin_driver</name>
  <version>0.1.0</version>
  <description>The driver node (sim, serial and I2C backends), the serial protocol codec and the serial device twin.</description>
  <maintainer email="skin-stack@example.org">skin stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>skin_interfaces</exec_depend>
  <exec_depend>skin_model</exec_depend>
  <exec_depend>skin_ros</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>skin_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-smbus2</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
