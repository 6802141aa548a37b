#!/usr/bin/env python3
"""
A process that sends garbage on every topic a mission's nodes subscribe to, until stopped.

    garbage_node.py NUM_UAVS

For each topic (every agent's observation, policy and action, /transition, /world_state,
/metrics, /recorder/status) it publishes, in turn: random bytes as a serialized message
(random CDR), a message of the right type with arrays of the wrong sizes, and one with NaN
and inf in every float field. It logs how many it sent.
"""

import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from uav_common import graph
from uav_msgs.msg import (Action, Metric, Metrics, Observation, PolicyWeights, Tensor,
                          Transition, WorldState)

BAD = np.array([np.nan, np.inf, -np.inf], np.float32)


def wrong_sizes(msg_type):
    """Return a message whose array fields have sizes no reader expects."""
    message = msg_type()
    for name, kind in msg_type.get_fields_and_field_types().items():
        if name == 'auth_tag':
            continue
        if kind.startswith('sequence<float'):
            setattr(message, name, [1.0] * 7)
        elif kind.startswith('sequence<uint8') or kind.startswith('sequence<uint'):
            setattr(message, name, [200] * 3)
        elif kind.startswith('sequence<boolean'):
            setattr(message, name, [True] * 5)
        elif kind in ('uint32', 'uint64'):
            setattr(message, name, 3)
    if msg_type is PolicyWeights:
        message.version, message.epoch = 10**9, 2**63
        message.tensors = [Tensor(name='net.0.weight', shape=[2, 2], data=[1.0])]
    return message


def non_finite(msg_type):
    """Return a message with NaN and inf in every float field (arrays sized plausibly)."""
    message = msg_type()
    for name, kind in msg_type.get_fields_and_field_types().items():
        if kind.startswith('sequence<float'):
            setattr(message, name, np.resize(BAD, 91 * 5).tolist())
        elif kind in ('float', 'double'):
            setattr(message, name, float('nan'))
    if msg_type is Metrics:
        message.metrics = [Metric(key='sim/fallbacks', value=float('nan')),
                           Metric(key='recorder/matched_topics', value=float('inf'))]
    return message


class Garbage(Node):
    """Publishes garbage of three kinds on every subscribed topic of the mission."""

    def __init__(self, num_uavs):
        super().__init__('garbage')
        topics = [(f'/uav_{i}/{name}', msg_type, graph_name) for i in range(num_uavs)
                  for name, msg_type, graph_name in (
                      ('observation', Observation, 'observation'),
                      ('policy', PolicyWeights, 'policy'), ('action', Action, 'action'))]
        topics += [('/transition', Transition, 'transition'),
                   ('/world_state', WorldState, 'world_state'),
                   ('/metrics', Metrics, 'metrics'),
                   ('/recorder/status', Metrics, 'recorder/status')]
        self.publishers_ = [(self.create_publisher(t, topic, graph.qos_profile(g, 'writer')), t)
                            for topic, t, g in topics]
        self.rng = np.random.default_rng(0)
        self.sent = 0
        self.create_timer(0.05, self._send)

    def _send(self):
        for publisher, msg_type in self.publishers_:
            publisher.publish(b'\x00\x01\x00\x00' + self.rng.bytes(int(self.rng.integers(0, 300))))
            publisher.publish(wrong_sizes(msg_type))
            publisher.publish(non_finite(msg_type))
            self.sent += 3
        if self.sent % (300 * len(self.publishers_)) < 3 * len(self.publishers_):
            self.get_logger().info(f'sent {self.sent} garbage messages')


def main(args=None):
    """Send garbage until interrupted."""
    rclpy.init(args=args)
    node = Garbage(int(sys.argv[1]))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[2:]))
