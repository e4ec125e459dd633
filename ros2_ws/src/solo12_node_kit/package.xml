<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>solo12_node_kit</name>
  <version>0.1.0</version>
  <description>What every node of the SOLO12 stack is built with: run_node and its executor, stop signals, parameters, the topic QoS of docs/interfaces.md, real-time scheduling and the fixed-rate loop. Depends on no other package of the stack.</description>
  <maintainer email="dev@solo12-stack.org">SOLO12 stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
