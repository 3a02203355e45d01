<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hls_common</name>
  <version>0.1.0</version>
  <description>Plumbing shared by every package of the HLS suite: QoS profiles, the spin loop, real-time scheduling, node main(), the one params-file loader, the ament lookup of config files, topic names, time stamps, base errors, the plant constants' names, the one Tustin/Stribeck friction law, the drive interface's types and the CAN bus of a params file.</description>
  <maintainer email="hls-suite@example.com">HLS suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <depend>hls_interfaces</depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-llvmlite</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-can-remote-pip</exec_depend>
  <exec_depend>python3-canopen-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
