"""
Imported before numpy by an agent node: numpy's OpenBLAS runs one thread, not one per core.

An agent's forward pass is a few small matmuls per tick. With OpenBLAS's default pool
(one thread per core, idle threads spinning) five agents and the simulator on two cores
fight each other: a B = 256 mission ran at a fraction of its single-thread speed. The
environment variable is read when numpy loads OpenBLAS, so this module must come first;
a value already set (``OPENBLAS_NUM_THREADS=2 ros2 run ...``) is kept.
"""

import os

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
