"""
One UAV's decentralized actor: its Q-network over the local observation, and its node.

Pure-core modules of this package (everything but ``*_node.py``) use numpy only (no torch:
a UAV host installs none) and never import rclpy; an agent node holds the weights of its
own UAV alone, read from the published policy format (``uav_agent.policy_format``) or
received from the trainer (``uav_agent.policy_weights``). The heuristic baselines fly
here too.
"""
