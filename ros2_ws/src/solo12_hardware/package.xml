<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>solo12_hardware</name>
  <version>0.1.0</version>
  <description>SOLO12 hardware driver: hardware_node on ODRI, or on a PyBullet stand-in for the drivers.</description>
  <maintainer email="dev@solo12-stack.org">SOLO12 stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <!-- run_node, parameters, QoS, RateLoop, real-time helpers -->
  <exec_depend>solo12_node_kit</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- robot constants, the PD law, the PyBullet model -->
  <exec_depend>solo12_description</exec_depend>
  <!-- the /joint_commands codec and command acceptance shared with sim_node -->
  <exec_depend>solo12_pd_bridge</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pybullet</exec_depend>
  <!-- odri-control-interface and master-board (pip wheels, requirements.txt) for adapter:=odri -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
