<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hls_tools</name>
  <version>0.1.0</version>
  <description>Tools around the HLS graph: the rosbag2 recorder node, bag writer, recovery and reader, metrics, reports, offline replay, the fused offline closed loop and the open-loop experiments on the command line.</description>
  <maintainer email="hls-suite@example.com">HLS suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ballscrew_sim</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>hls_common</exec_depend>
  <exec_depend>hls_controller</exec_depend>
  <exec_depend>hls_design</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-control</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-optuna</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
