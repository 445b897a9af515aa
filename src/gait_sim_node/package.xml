<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gait_sim_node</name>
  <version>0.1.0</version>
  <description>MuJoCo HOAP-2 model, central pattern generator gait, trial execution and the simulator node.</description>
  <maintainer email="maintainers@gait-optimizer.org">Gait optimizer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <!-- /tf: the system's tf2_msgs, or vendor/tf2_msgs where ROS 2 comes from PyPI wheels (setup.sh) -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>gait_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- PyPI-only dependencies (mujoco, dtaidistance, cma, rosbags) come from requirements.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
