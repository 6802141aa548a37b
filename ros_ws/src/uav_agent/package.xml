<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uav_agent</name>
  <version>0.1.0</version>
  <description>Decentralized per-UAV actor (a numpy Q-network, no torch), the published policy format it reads, the heuristic baselines, and the agent node that flies them on local observations only.</description>
  <maintainer email="maintainers@uav-relay-marl.org">uav-relay-marl maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>uav_common</exec_depend>
  <exec_depend>uav_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
