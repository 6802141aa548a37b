<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uav_common</name>
  <version>0.1.0</version>
  <description>Shared plumbing of uav-relay-marl: config schemas and registry, graph contract, message and bag codecs, reward terms, the policy interface.</description>
  <maintainer email="maintainers@uav-relay-marl.org">uav-relay-marl maintainers</maintainer>
  <license>Apache-2.0</license>


  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>uav_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
