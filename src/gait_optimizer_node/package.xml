<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gait_optimizer_node</name>
  <version>0.1.0</version>
  <description>The four gait optimisers of Wehner and Bennewitz (2011) plus CMA-ES, the OptimizeGait action server, the optimize client, the graph launcher and the offline studies.</description>
  <maintainer email="maintainers@gait-optimizer.org">Gait optimizer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>gait_interfaces</exec_depend>
  <!-- the run recorder (the optimizer records each run through it), and the replay / bag_info
       executables kept under this package's name -->
  <exec_depend>gait_recorder</exec_depend>
  <!-- the simulator's trial runner, balance filter and spin helpers, the human reference, the verdict
       functions (the optimisers, experiment, margin, calibrate) -->
  <exec_depend>gait_sim_node</exec_depend>
  <exec_depend>mocap_preprocessor_node</exec_depend>
  <exec_depend>stability_monitor_node</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- launch/graph.launch.py (ros2 launch on a full ROS 2 install; not needed by `graph`) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- PyPI-only dependencies (mujoco, dtaidistance, cma, rosbags) come from requirements.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
