<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hopper_tools</name>
  <version>0.1.0</version>
  <description>The operator's tools: the hopper command (robot verbs, topic, bag) and the Foxglove bridge.</description>
  <maintainer email="dev@hopper.example">Hopper developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>hopper_ros</exec_depend>
  <exec_depend>hopper_msgs</exec_depend>
  <!-- the MCAP writer (bag recover) and the ros2msg schema text (bridge) live with the recorder -->
  <exec_depend>hopper_bringup</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- mcap, mcap-ros2-support, matplotlib and foxglove-sdk come from PyPI (requirements/python.txt) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
