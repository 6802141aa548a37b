#!/usr/bin/env python3
"""
A stranger on a mission's domain that attacks what the nodes act on, for the trust tests.

    stranger_node.py RUN/config.yaml ATTACK [--flood-rate 10000 --flood-s 10]

It reads the mission's resolved config (dimensions only; it never sees the mission key).
ATTACK is one of:

* ``ahead``: answers each genuine ``/uav_<i>/observation`` of tick t at once with a
  well-formed copy for tick t + 1, zeros for o_i and a mask that allows one action only:
  untagged, tagged under a key of its own, and with the genuine message's tag kept;
* ``replay``: sends again, as received (genuine tags), the observations of every agent and
  the world states of earlier ticks (5 and 50 ticks back) each time a new one arrives;
* ``status``: publishes "every topic matched" on ``/recorder/status`` (untagged, under its
  own key) 20 times a second, and replays the recorder's own earlier reports;
* ``fuzz``: on every topic of the graph contract, in turn: random bytes, a message
  truncated, lengths that disagree with the header, out-of-range values (ticks of
  2^64 - 1, agent ids, actions and flags of 255, NaN), arrays that claim 2^31 elements
  over 256 KiB; then a flood of ``--flood-rate`` messages/s for ``--flood-s`` s spread
  over every topic; then the first kinds again until stopped.

It logs what it sent (``sent so far: {...}``), so a test can see it was running.
"""

import argparse
import collections
import secrets
import struct
import sys
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.serialization import serialize_message
from uav_common import cdr, graph
from uav_common.auth import MissionKey
from uav_common.bags import message_class
from uav_common.registry import resolve_sections
from uav_common.swarm_messages import action_bytes, metrics_message, observation_bytes
from uav_msgs.msg import Observation

ATTACKS = ('ahead', 'replay', 'status', 'fuzz')
HUGE = 2**31  # elements a huge array claims
HUGE_BYTES = 2**18  # bytes it holds: 256 KiB (a 4 MB payload failed in Fast DDS's writer)


class Stranger(Node):
    """Attacks the mission whose config it read; counts what it sent per kind."""

    def __init__(self, config, attack, flood_rate, flood_s):
        super().__init__('stranger')
        sections = resolve_sections([config])
        self.world, self.num_worlds = sections['world'], sections['training'].num_worlds
        self.attack = attack
        self.own_key = MissionKey(secrets.token_bytes(32), 'stranger')
        self.sent = collections.Counter()
        self.rng = np.random.default_rng(0)
        self.flood_rate, self.flood_s = flood_rate, flood_s
        self.publishers_ = {}
        n = self.world.num_uavs
        for spec in graph.TOPICS.values():
            for agent in (range(n) if spec.per_agent else (None,)):
                name = graph.full_name(spec.name, agent)
                self.publishers_[name] = (spec, self.create_publisher(
                    message_class(spec.msg_type), name, graph.qos_profile(spec.name, 'writer')))
        self.history = collections.defaultdict(collections.deque)  # topic -> genuine bytes
        if attack in ('ahead', 'replay'):
            for agent in range(n):
                topic = graph.full_name('observation', agent)
                self.create_subscription(
                    message_class('uav_msgs/msg/Observation'), topic,
                    lambda data, t=topic: self._on_genuine(t, data),
                    graph.qos_profile('observation', 'reader'), raw=True)
        if attack == 'replay':
            self.create_subscription(message_class('uav_msgs/msg/WorldState'), '/world_state',
                                     lambda data: self._on_genuine('/world_state', data),
                                     graph.qos_profile('world_state', 'reader'), raw=True)
        if attack == 'status':
            self.create_subscription(message_class('uav_msgs/msg/Metrics'), '/recorder/status',
                                     lambda data: self._on_genuine('/recorder/status', data),
                                     graph.qos_profile('recorder/status', 'reader'), raw=True)
            self.create_timer(0.05, self._spoof_status)
        if attack == 'fuzz':
            self.payloads = {topic: self._fuzz_payloads(spec)
                             for topic, (spec, _) in self.publishers_.items()}
            self.started = time.monotonic()
            self.flooded = False
            self.create_timer(0.05, self._fuzz)
        self.create_timer(2.0, lambda: self.get_logger().info(f'sent so far: {dict(self.sent)}'))

    def publish(self, topic, data, kind):
        """Publish raw bytes on ``topic``, counted under ``kind`` (or as refused by DDS)."""
        from rclpy._rclpy_pybind11 import RCLError
        try:
            self.publishers_[topic][1].publish(bytes(data))
        except RCLError:
            self.sent[f'{kind} refused by the writer'] += 1
            return
        self.sent[kind] += 1

    # ----------------------------------------------------------- ahead, replay
    def _on_genuine(self, topic, data):
        if self.attack == 'ahead':
            self._ahead(topic, data)
            return
        history = self.history[topic]
        if self.attack == 'status':
            history.append(bytes(data))
            return
        history.appendleft(bytes(data))
        while len(history) > 51:
            history.pop()
        for back in (5, 50):
            if len(history) > back:
                self.publish(topic, history[back], f'replay {topic.split("/")[-1]}')

    def _ahead(self, topic, data):
        """Send copies of a genuine observation for the next tick: o_i zeros, one action."""
        genuine = cdr.decode(data, Observation)
        tick, agent = genuine.tick, genuine.agent_id
        b, actions = self.num_worlds, self.world.num_actions
        mask = np.zeros((b, actions), bool)
        mask[:, 5 * len(self.world.power_levels_w)] = True  # 'up' at the lowest power
        forged = observation_bytes(tick + 1, agent, np.zeros((b, self.world.obs_dim), np.float32),
                                   mask, np.zeros(b, bool), (tick + 1) * 0.1)
        self.publish(topic, forged, 'ahead untagged')
        self.publish(topic, self.own_key.sign_serialized(forged, Observation), 'ahead own key')
        self.publish(topic, forged[:4] + data[4:36] + forged[36:], 'ahead genuine tag')

    def _spoof_status(self):
        topics = len(graph.recorded_topics(self.world.num_uavs))
        message = metrics_message('recorder', 10**9, 0, {
            'recorder/matched_topics': topics, 'recorder/unmatched_topics': 0,
            'recorder/default_topics': 1.0, 'recorder/messages': 0,
            'recorder/dropped_messages': 0}, 0.0)
        self.publish('/recorder/status', serialize_message(message), 'status untagged')
        self.publish('/recorder/status', self.own_key.sign(message), 'status own key')
        for old in list(self.history['/recorder/status'])[:-1]:  # all but the newest report
            self.publish('/recorder/status', old, 'status replay')

    # ------------------------------------------------------------------ fuzz
    def _fuzz_payloads(self, spec):
        """Return ``[(kind, bytes)]`` of malformed messages for a topic of ``spec``."""
        rng = self.rng
        payloads = [('random', b'\x00\x01\x00\x00' + rng.bytes(int(rng.integers(0, 300)))),
                    ('empty', b''), ('big endian', b'\x00\x00\x00\x00' + rng.bytes(64))]
        genuine = self._plausible(spec)
        if genuine is not None:
            payloads += [('truncated', genuine[:len(genuine) // 2]),
                         ('lengths', self._wrong_lengths(spec)),
                         ('out of range', self._out_of_range(spec)),
                         ('own key', self._own_key(spec, genuine))]
        payloads.append(('huge', self._huge(spec)))
        return [(kind, data) for kind, data in payloads if data is not None]

    def _plausible(self, spec):
        """Return a well-formed message of the topic's type (zero tag), or None."""
        b, wc = self.num_worlds, self.world
        if spec.msg_type.endswith('/Observation'):
            return observation_bytes(3, 1, np.zeros((b, wc.obs_dim), np.float32),
                                     np.ones((b, wc.num_actions), bool), np.zeros(b, bool), 0.3)
        if spec.msg_type.endswith('/Action'):
            return action_bytes(3, 1, np.zeros(b, np.int64), 1, 0.0, 'ctde', 0.3)
        if spec.msg_type.endswith('/Metrics'):
            return serialize_message(metrics_message('sim', 3, 3, {'team/collisions': 0.0}, 0.3))
        return None

    def _wrong_lengths(self, spec):
        b, wc = self.num_worlds, self.world
        if spec.msg_type.endswith('/Observation'):
            return observation_bytes(3, 1, np.zeros((b + 2, wc.obs_dim - 1), np.float32),
                                     np.ones((b, wc.num_actions), bool), np.zeros(b, bool), 0.3)
        if spec.msg_type.endswith('/Action'):
            return action_bytes(3, 1, np.zeros(b + 3, np.int64), 1, 0.0, 'ctde', 0.3)
        return None

    def _out_of_range(self, spec):
        b, wc = self.num_worlds, self.world
        if spec.msg_type.endswith('/Observation'):
            data = bytearray(observation_bytes(
                2**64 - 1, 2**32 - 1, np.full((b, wc.obs_dim), np.nan, np.float32),
                np.zeros((b, wc.num_actions), bool), np.ones(b, bool), 0.3))
            return bytes(data)
        if spec.msg_type.endswith('/Action'):
            return action_bytes(2**64 - 1, 2**32 - 1, np.full(b, 255), 2**64 - 1, float('nan'),
                                'x' * 1000, 0.3)
        if spec.msg_type.endswith('/Metrics'):
            return serialize_message(metrics_message('recorder', 2**64 - 1, 2**64 - 1, {
                'recorder/matched_topics': float('inf'), 'sim/fallbacks': -1e308}, 0.3))
        return None

    def _own_key(self, spec, genuine):
        return self.own_key.sign_serialized(genuine, message_class(spec.msg_type))

    def _huge(self, spec):
        """Return a tag's place, a length of 2^31 elements, then 256 KiB of random bytes."""
        head = b'\x00\x01\x00\x00' + bytes(32)
        return head + struct.pack('<I', HUGE) + self.rng.bytes(HUGE_BYTES)

    def _fuzz(self):
        now = time.monotonic() - self.started
        if not self.flooded and now >= 1.0:
            self._flood()
            self.flooded = True
            return
        for topic, payloads in self.payloads.items():
            for kind, data in payloads:
                if kind == 'huge' and self.rng.random() > 0.02:
                    continue  # about ten huge messages a second over all topics
                self.publish(topic, data, kind)

    def _flood(self):
        """``flood_rate`` small forged messages a second for ``flood_s``, over every topic."""
        small = [(topic, data) for topic, payloads in self.payloads.items()
                 for kind, data in payloads if kind in ('own key', 'random')]
        began = time.monotonic()
        sent = 0
        while time.monotonic() - began < self.flood_s:
            due = int((time.monotonic() - began) * self.flood_rate)
            while sent < due:
                topic, data = small[sent % len(small)]
                self.publish(topic, data, 'flood')
                sent += 1
            time.sleep(0.001)
        self.get_logger().info(f'flood: {sent} messages in {time.monotonic() - began:.1f} s '
                               f'over {len(self.payloads)} topics')


def main(args=None):
    """Attack until interrupted."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('config')
    parser.add_argument('attack', choices=ATTACKS)
    parser.add_argument('--flood-rate', type=float, default=10_000)
    parser.add_argument('--flood-s', type=float, default=10.0)
    parsed, ros_args = parser.parse_known_args(args)
    rclpy.init(args=ros_args)
    node = Stranger(parsed.config, parsed.attack, parsed.flood_rate, parsed.flood_s)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.get_logger().info(f'sent in all: {dict(node.sent)}')
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
