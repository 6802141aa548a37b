"""
The world of the UAV relay network under jamming, its env faces, and the node that simulates it.

Pure-core modules of this package (everything but ``*_node.py``) never import rclpy, so the
world model runs offline, in tests and in training loops alike (numpy, and numba for the
compiled step; the TorchRL face alone imports torch).
"""
