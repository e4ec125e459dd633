<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>solo12_description</name>
  <version>0.1.0</version>
  <description>SOLO12 robot model generated from example-robot-data for MuJoCo and PyBullet, and the robot constants every other package imports.</description>
  <maintainer email="dev@solo12-stack.org">SOLO12 stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <!-- run_node, parameters, QoS, real-time helpers: the node kit, the lowest package -->
  <exec_depend>solo12_node_kit</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <!-- the SOLO12 URDF and meshes (PyPI wheel example-robot-data in the venv) -->
  <exec_depend>example-robot-data</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- pip: mujoco, pybullet, array-api-compat (no apt packages on Ubuntu 24.04; requirements.txt
       pins them). array-api-compat: solo12_description.arrays, one formula for numpy and torch -->
  <exec_depend>python3-mujoco</exec_depend>
  <exec_depend>python3-pybullet</exec_depend>
  <exec_depend>python3-array-api-compat</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
