<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uav_recorder</name>
  <version>0.1.0</version>
  <description>Recording of uav-relay-marl: the recorder node that writes the swarm's topics to a rosbag2 bag (v9, MCAP, each topic's offered QoS), and uav_bag to inspect, repair and replay one.</description>
  <maintainer email="maintainers@uav-relay-marl.org">uav-relay-marl maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>uav_common</exec_depend>
  <exec_depend>uav_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
