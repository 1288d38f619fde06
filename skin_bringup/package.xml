<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>skin_bringup</name>
  <version>0.1.0</version>
  <description>Configuration (skins, materials, stacks), launch files and the DDS loopback profile of the skin stack.</description>
  <maintainer email="skin-stack@example.org">skin stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>skin_model</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>skin_driver</exec_depend>
  <exec_depend>skin_estimation</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>skin_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
