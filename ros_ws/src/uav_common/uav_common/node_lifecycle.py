"""
Start and stop a node process the same way in every executable.

``start_node`` initialises rclpy and builds the node; a bad config (or checkpoint, or bag)
prints ``<executable>: error: ...`` and gives None, so ``main`` returns 2 without a
traceback. ``stop_node`` takes the node out of its executor, destroys it and shuts rclpy
down (idempotently). rclpy is imported only when they are called.
"""

import sys

from uav_common.params import ConfigError


def start_node(node_class, executable, errors=(ConfigError, ValueError, OSError), args=None,
               **init_options):
    """
    Return ``node_class()`` after ``rclpy.init``, or None after printing a startup error.

    :param executable: the name in the error line (e.g. ``'agent_node'``).
    :param errors: the exception types that mean bad input rather than a bug.
    :param init_options: passed to ``rclpy.init`` (e.g. ``signal_handler_options``).
    """
    import rclpy
    rclpy.init(args=args, **init_options)
    try:
        return node_class()
    except errors as error:
        print(f'{executable}: error: {error}', file=sys.stderr)
        rclpy.try_shutdown()
        return None


def stop_node(node, executor=None):
    """Remove ``node`` from ``executor`` (if any), destroy it and shut rclpy down."""
    import rclpy
    if executor is not None:
        executor.remove_node(node)
    node.destroy_node()
    rclpy.try_shutdown()
