#!/usr/bin/env python3
"""
A rogue process on a mission's domain, for the control-plane tests: it forges everything.

    rogue_node.py RUN/config.yaml [--replay-key KEYFILE --other-mission ID]

It reads the mission's resolved config (dimensions only; it never sees the mission key) and,
until stopped:

* publishes weights for every agent with a valid sha256 digest, epoch 2^63 and version
  10^9, untagged and tagged under a random key, on ``/uav_<i>/policy``;
* answers every observation of ``/uav_1`` at once with its own action ('up' at the lowest
  power) on ``/uav_1/action``, for the tick it read;
* publishes transitions of random numbers with a huge tick on ``/transition``;
* with ``--replay-key``: weights tagged under the *real* key but another mission id, what a
  weights message recorded in another mission with the same key file is.

It logs one line per kind sent, so a test can see it was running.
"""

import argparse
import secrets
import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
import torch
from uav_agent.actor import architecture_name
from uav_agent.policy_weights import weights_message
from uav_common import graph
from uav_common.auth import MissionKey
from uav_common.registry import resolve_sections
from uav_common.swarm_messages import action_message, transition_message
from uav_msgs.msg import Action, Observation, PolicyWeights, Transition
from uav_trainer.q_network import StackedQNetwork


class Rogue(Node):
    """Forges weights, actions and transitions of the mission it reads the config of."""

    def __init__(self, config, replay_key=None, other_mission=''):
        super().__init__('rogue')
        sections = resolve_sections([config])
        wc, self.hidden = sections['world'], sections['learner'].actor_hidden
        self.world = wc
        self.num_worlds = sections['training'].num_worlds
        self.fake_key = MissionKey(secrets.token_bytes(32), 'rogue')
        self.replay_key = (MissionKey.from_file(replay_key, other_mission)
                           if replay_key else None)
        actors = StackedQNetwork(wc.num_uavs, wc.obs_dim, wc.num_actions, self.hidden)
        self.tensors = [{k: v.numpy() for k, v in actors.agent_tensors(i).items()}
                        for i in range(wc.num_uavs)]
        self.weight_pubs = [self.create_publisher(PolicyWeights, f'/uav_{i}/policy',
                                                  graph.qos_profile('policy', 'writer'))
                            for i in range(wc.num_uavs)]
        self.action_pub = self.create_publisher(Action, '/uav_1/action',
                                                graph.qos_profile('action', 'writer'))
        self.transition_pub = self.create_publisher(Transition, '/transition',
                                                    graph.qos_profile('transition', 'writer'))
        self.create_subscription(Observation, '/uav_1/observation', self._answer,
                                 graph.qos_profile('observation', 'reader'))
        self.sent = {'weights': 0, 'actions': 0, 'transitions': 0, 'replays': 0}
        self.create_timer(0.2, self._forge)

    def _weights(self, agent, key=None):
        message = weights_message(agent, 10**9, architecture_name(self.hidden),
                                  self.world.obs_dim, self.world.num_actions,
                                  self.tensors[agent], epoch=2**63)
        return message if key is None else key.sign(message)

    def _forge(self):
        for agent, publisher in enumerate(self.weight_pubs):
            publisher.publish(self._weights(agent))
            publisher.publish(self._weights(agent, self.fake_key))
            if self.replay_key is not None:
                publisher.publish(self._weights(agent, self.replay_key))
                self.sent['replays'] += 1
        self.sent['weights'] += 2 * len(self.weight_pubs)
        b, n, wc = self.num_worlds, self.world.num_uavs, self.world
        rng = np.random.default_rng(self.sent['transitions'])
        batch = {'state': rng.normal(size=(b, wc.state_dim)).astype(np.float32),
                 'observations': rng.normal(size=(b, n, wc.obs_dim)).astype(np.float32),
                 'actions': np.zeros((b, n), np.int64),
                 'global_reward': np.full(b, 1e6, np.float32),
                 'individual_rewards': np.full((b, n), 1e6, np.float32),
                 'global_terms': np.full((b, 4), 1e6, np.float32),
                 'individual_terms': np.full((b, n, 3), 1e6, np.float32),
                 'next_state': rng.normal(size=(b, wc.state_dim)).astype(np.float32),
                 'next_observations': rng.normal(size=(b, n, wc.obs_dim)).astype(np.float32),
                 'next_action_mask': np.ones((b, n, wc.num_actions), bool),
                 'terminated': np.zeros(b, bool), 'truncated': np.zeros(b, bool),
                 'policy_versions': np.zeros(n, np.uint64)}
        message = transition_message(10**6 + self.sent['transitions'], batch, 0.0)
        self.transition_pub.publish(message)
        self.transition_pub.publish(self.fake_key.sign(message))
        self.sent['transitions'] += 2
        if self.sent['transitions'] % 20 == 2:
            self.get_logger().info(f'forged so far: {self.sent}')

    def _answer(self, observation):
        up_lowest = 5 * len(self.world.power_levels_w)
        message = action_message(observation.tick, 1,
                                 np.full(observation.num_worlds, up_lowest), 10**9, 0.0,
                                 'ctde', 0.0)
        self.action_pub.publish(message)
        self.action_pub.publish(self.fake_key.sign(message))
        self.sent['actions'] += 2


def main(args=None):
    """Forge until interrupted."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('config')
    parser.add_argument('--replay-key')
    parser.add_argument('--other-mission', default='another-mission')
    parsed, ros_args = parser.parse_known_args(args)
    torch.set_num_threads(1)
    rclpy.init(args=ros_args)
    node = Rogue(parsed.config, parsed.replay_key, parsed.other_mission)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.get_logger().info(f'forged in all: {node.sent}')
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
