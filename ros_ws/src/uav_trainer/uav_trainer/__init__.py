"""
Centralized training: Q-networks, critic, replay, learner, checkpoints, policy files, node.

Pure-core modules of this package (everything but ``*_node.py``) use torch and numpy only
and never import rclpy; only the trainer sees the global state.
"""
