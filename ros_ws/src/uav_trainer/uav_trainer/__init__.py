"""
Centralized training: the critic over the global state, replay, the learner, its node.

Pure-core modules of this package (everything but ``*_node.py``) use torch and numpy only
and never import rclpy; only the trainer sees the global state.
"""
