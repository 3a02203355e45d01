<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ballscrew_sim</name>
  <version>0.1.0</version>
  <description>Ball-screw table simulator with Tustin/Stribeck friction, stick/slip, encoder quantisation and travel limits, plus the simulator node (lockstep or real time), open-loop experiments, spectrum and friction identification, and a simulated CiA 402 servo drive on a CANopen bus (cia402_drive).</description>
  <maintainer email="hls-suite@example.com">HLS suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>hls_common</exec_depend>
  <depend>hls_interfaces</depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-canopen-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
