<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>solo12_sim</name>
  <version>0.1.0</version>
  <description>PyBullet simulation node for SOLO12 on generated terrain and evaluation courses, bringup launcher and launch file.</description>
  <maintainer email="dev@solo12-stack.org">SOLO12 stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <!-- run_node, parameters, QoS, real-time helpers: the node kit, the lowest package -->
  <exec_depend>solo12_node_kit</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>solo12_description</exec_depend>
  <exec_depend>solo12_terrain_classifier</exec_depend>
  <exec_depend>solo12_policy</exec_depend>
  <exec_depend>solo12_pd_bridge</exec_depend>
  <exec_depend>solo12_teleop</exec_depend>
  <exec_depend>solo12_hardware</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pybullet</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
