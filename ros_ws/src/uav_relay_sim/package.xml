<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uav_relay_sim</name>
  <version>0.1.0</version>
  <description>Batched world model of the UAV relay network under jamming (the numpy reference and a compiled numba step), its PettingZoo and TorchRL faces, the in-process evaluation, and the simulator node.</description>
  <maintainer email="maintainers@uav-relay-marl.org">uav-relay-marl maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-gymnasium-pip</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pettingzoo-pip</exec_depend>
  <exec_depend>python3-tensordict-pip</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-torchrl-pip</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>uav_common</exec_depend>
  <exec_depend>uav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>


  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
