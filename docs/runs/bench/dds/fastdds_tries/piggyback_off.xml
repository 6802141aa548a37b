<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults for the swarm (scripts/env.sh exports FASTRTPS_DEFAULT_PROFILES_FILE to
  this file unless it is set already; the launcher passes it to every node it starts).

  Only the writers' heartbeat period changes: 100 ms instead of Fast DDS's 3 s. A reliable
  reader acknowledges what it holds when a heartbeat asks, so the simulator's end-of-mission
  wait for every reader's acknowledgement (wait_for_all_acked) took up to 3 s (2.7 s
  measured) and now takes about 0.1 s. Everything the ROS QoS sets (reliability,
  durability, history, depth) still comes from the graph contract (uav_common/graph.py):
  rmw_fastrtps applies it over this profile. The extra heartbeats are a few dozen small
  packets a second per host.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="uav_relay_marl_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
    <qos>
      <disable_heartbeat_piggyback>true</disable_heartbeat_piggyback>
    </qos>
  </data_writer>
</profiles>
