<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>stability_monitor_node</name>
  <version>0.1.0</version>
  <description>Fall detection and foot-pressure regularity verdicts for every simulated run.</description>
  <maintainer email="maintainers@gait-optimizer.org">Gait optimizer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>gait_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- gait_sim_node.spin: how every node executable handles signals and spins (entry_points, monitor_node).
       Nothing uphill: the threshold calibration moved to gait_optimizer_node (`calibrate`). -->
  <exec_depend>gait_sim_node</exec_depend>
  <!-- PyPI-only dependencies (mujoco, dtaidistance, cma, rosbags) come from requirements.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
