"""
Recording: the recorder node that writes the swarm's topics to a bag, and ``uav_bag``.

``recorder_node`` records what the graph contract marks as recorded (rosbag2 v9, MCAP,
each topic's offered QoS); ``uav_bag`` inspects, repairs and replays such a bag. Neither
imports the simulator, the agents or the trainer: only ``uav_common`` (the contract, the
bag codecs) and ``uav_msgs``.
"""
