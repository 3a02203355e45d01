<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hls_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the HLS graph: launch file, scenarios, graph description, the process runner and supervisor, the composed graph, the demo and the hls command.</description>
  <maintainer email="hls-suite@example.com">HLS suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ballscrew_sim</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>hls_common</exec_depend>
  <exec_depend>hls_canopen</exec_depend>
  <exec_depend>hls_controller</exec_depend>
  <exec_depend>hls_interfaces</exec_depend>
  <exec_depend>hls_design</exec_depend>
  <exec_depend>hls_tools</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the pytest plugin (hls_run, hls_baseline) -->
  <exec_depend>python3-pytest</exec_depend>
  <!-- hls demo's fork server (demo_preload.py) imports these once for its children -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-control</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
