#!/usr/bin/env python3
"""
Echo node for the message round-trip test: a second, independent process.

For each message type named on the command line it subscribes to ``roundtrip/in/<Type>``
and publishes every message it receives, as the deserialized object, on
``roundtrip/out/<Type>``: each message is decoded and encoded again in this process. With
``--raw`` it republishes the serialized bytes as they arrived instead (what a tag covers).
"""

import argparse
import importlib

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy


class RoundtripEcho(Node):
    """Republishes what arrives on roundtrip/in/<Type> to roundtrip/out/<Type>."""

    def __init__(self, type_names, raw=False):
        super().__init__('roundtrip_echo')
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self._keep = []
        for type_name in type_names:
            package, name = type_name.split('/')
            msg_class = getattr(importlib.import_module(f'{package}.msg'), name)
            publisher = self.create_publisher(msg_class, f'roundtrip/out/{name}', qos)
            self._keep.append(self.create_subscription(
                msg_class, f'roundtrip/in/{name}', publisher.publish, qos, raw=raw))
        self.get_logger().info(f'echoing {len(type_names)} types' + (' raw' if raw else ''))


def main(args=None):
    """Run the echo node until interrupted."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('types', nargs='+', help='message types as package/Name')
    parser.add_argument('--raw', action='store_true', help='republish the received bytes')
    parsed, ros_args = parser.parse_known_args(args)
    rclpy.init(args=ros_args)
    node = RoundtripEcho(parsed.types, raw=parsed.raw)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
