"""
Shared plumbing of uav-relay-marl, under every other package.

The config schemas and their registry, the graph contract (topics, types, QoS), message and
bag codecs, the reward terms and the policy interface.

Pure: numpy, yaml and the message types only; never torch, and rclpy only inside
``graph.qos_profile`` (called by nodes). No package here imports the simulator for these.
"""
