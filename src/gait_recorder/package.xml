<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gait_recorder</name>
  <version>0.1.0</version>
  <description>Run recording: the run recorder node, rosbag2 bags (MCAP, sqlite3) via rosbags, bag_info and replay.</description>
  <maintainer email="maintainers@gait-optimizer.org">Gait optimizer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>gait_interfaces</exec_depend>
  <!-- the recorder records /tf: the system tf2_msgs, or vendor/tf2_msgs built by setup.sh -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- gait_sim_node.qos (the graph's QoS profiles, one copy) and gait_sim_node.spin (entry points) -->
  <exec_depend>gait_sim_node</exec_depend>
  <!-- PyPI-only dependencies (rosbags, mcap, zstandard, lz4) come from requirements.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
