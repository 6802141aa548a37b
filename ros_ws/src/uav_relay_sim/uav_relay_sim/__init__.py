"""
The world of the UAV relay network under jamming, and the node that simulates it.

Pure-core modules of this package (everything but ``*_node.py``) use numpy only and never
import rclpy, so the world model runs offline, in tests and in training loops alike.
"""
