<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uav_tools</name>
  <version>0.1.0</version>
  <description>The tools of uav-relay-marl: uav_bench (the benchmarks), uav_results (result tables, the results page, figures and diagnostics), uav_soak and uav_train_scenario. They import the other packages; none of those imports them.</description>
  <maintainer email="maintainers@uav-relay-marl.org">uav-relay-marl maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>domain_coordinator</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>uav_agent</exec_depend>
  <exec_depend>uav_bringup</exec_depend>
  <exec_depend>uav_common</exec_depend>
  <exec_depend>uav_msgs</exec_depend>
  <exec_depend>uav_relay_sim</exec_depend>
  <exec_depend>uav_trainer</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
