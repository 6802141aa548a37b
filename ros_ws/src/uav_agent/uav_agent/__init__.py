"""
One UAV's decentralized actor: its Q-network over the local observation, and its node.

Pure-core modules of this package (everything but ``*_node.py``) use torch and numpy only
and never import rclpy; an agent node holds the weights of its own UAV alone.
"""
