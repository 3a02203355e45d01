<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hls_canopen</name>
  <version>0.1.0</version>
  <description>A CiA 402 servo drive over CANopen in cyclic synchronous torque mode as a drive of the controller's in-process loop (plugin canopen_cia402 of hls_controller.drives): bring-up, the SYNC-driven cycle with a TPDO deadline, the state machine one step per period, latched faults and their reset.</description>
  <maintainer email="hls-suite@example.com">HLS suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hls_common</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-canopen-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
