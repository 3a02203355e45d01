<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hls_commission</name>
  <version>0.1.0</version>
  <description>Commissioning of a user's axis through the controller's Drive interface (any drive plugin: simulated, CANopen, a machine's own): safety envelope, friction passes and Stribeck fit, multisine FRF under a stabilising loop, model fit with uncertainties and the nu-gap, a design checked on the measured FRF, the identified axis file. It never imports the simulator.</description>
  <maintainer email="hls-suite@example.com">HLS suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hls_common</exec_depend>
  <exec_depend>hls_controller</exec_depend>
  <exec_depend>hls_design</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
