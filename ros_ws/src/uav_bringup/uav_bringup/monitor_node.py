"""
monitor_node: what a person watches: one status line per second, and metrics.csv.

    monitor_node --ros-args -p run_dir:=run -p mission_steps:=1000

Subscribes to ``metrics`` (the simulator's and the trainer's Metrics, each checked for the
mission's tag under ``swarm.key_file`` before it is read; the simulator
reports the weight versions the agents flew, so no agent topic is needed). Every message
is appended to ``metrics.csv`` in tidy form (``wall_s, source, tick, env_steps, key,
value``: one row per metric, so keys may come and go), and once per second it prints
tick, tick rate, throughput, collisions, weight versions and the trainer's progress on
one line.
"""

import csv
import dataclasses
from pathlib import Path
import sys
import time

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from uav_common import graph
from uav_common.auth import AuthError, DropCounter, mission_key, open_message
from uav_common.node_lifecycle import (executor_for, spin_until_stopped, start_node,
                                       stop_node)
from uav_common.registry import node_parameters, node_sections
from uav_common.swarm_messages import MessageError, read_metrics
from uav_msgs.msg import Metrics

COLUMNS = ('wall_s', 'source', 'tick', 'env_steps', 'key', 'value')


def status_line(latest, mission_steps, dropped_here=0):
    """
    Return the one-line status from the latest metrics of each source.

    :param dropped_here: metrics messages the monitor itself dropped.
    """
    sim, trainer = latest.get('sim', {}), latest.get('trainer', {})
    parts = []
    if sim:
        tick = int(sim['_tick'])
        parts.append(f'tick {tick}/{mission_steps}' if mission_steps else f'tick {tick}')
        parts.append(f'{sim.get("sim/tick_rate_hz", 0.0):.0f} ticks/s')
        parts.append(f'thr {sim.get("team/throughput_mbps", 0.0):.2f} Mbit/s')
        parts.append(f'collisions {int(sim.get("team/collisions", 0))}')
        parts.append(f'weights v{int(sim.get("sim/policy_version_min", 0))}'
                     f'..v{int(sim.get("sim/policy_version_max", 0))}')
        parts.append(f'fallbacks {int(sim.get("sim/fallbacks", 0))}')
    dropped = (sim.get('sim/dropped_messages', 0) + sim.get('sim/agent_dropped_messages', 0)
               + trainer.get('train/dropped_messages', 0) + dropped_here)
    if dropped:  # forged, replayed or malformed messages, every topic together
        parts.append(f'DROPPED {int(dropped)}')
    if trainer:
        parts.append(f'updates {int(trainer.get("train/updates", 0))}')
        parts.append(f'pushed v{int(trainer.get("train/weights_version", 0))}')
        if 'losses/critic' in trainer:
            parts.append(f'critic {trainer["losses/critic"]:.3g}')
        if trainer.get('train/owed_updates', 0) > 0:
            parts.append(f'backlog {int(trainer["train/owed_updates"])}')
    return ' | '.join(parts) if parts else 'waiting for the graph...'


@dataclasses.dataclass(frozen=True)
class MonitorNodeParameters:
    """The monitor node's own parameters (``-p run_dir:=RUN``)."""

    run_dir: str = ''
    """Where metrics.csv goes ('' for the status line only)."""
    mission_steps: int = 0
    """Ticks of the mission, for the progress in the status line (0: unknown)."""


class MonitorNode(Node):
    """Metrics to CSV and to a status line."""

    def __init__(self):
        """Open metrics.csv in the run folder (if given) and subscribe."""
        super().__init__('monitor', automatically_declare_parameters_from_overrides=True)
        params = self.get_parameters_by_prefix('')
        own = node_parameters(params, MonitorNodeParameters, 'monitor')
        swarm = node_sections(params)['swarm']
        self.key = mission_key(swarm.key_file, swarm.mission_id)
        run_dir, self.mission_steps = own.run_dir, own.mission_steps
        self.start = time.monotonic()
        self.latest = {}
        self.file = None
        if run_dir:
            path = Path(run_dir) / 'metrics.csv'
            path.parent.mkdir(parents=True, exist_ok=True)
            new = not path.exists()
            self.file = open(path, 'a', newline='')
            self.writer = csv.writer(self.file)
            if new:
                self.writer.writerow(COLUMNS)
        # Raw bytes: the tag is checked on what came over the wire, before decoding.
        self.metrics_topic = self.create_subscription(
            Metrics, 'metrics', self._on_metrics,
            graph.qos_profile('metrics', 'reader'), raw=True).topic_name
        self.drops = DropCounter(self.get_logger().warning, alarm=self.get_logger().error)
        self.create_timer(1.0, self._print_status)

    def _on_metrics(self, serialized):
        try:
            message = open_message(self.key, serialized, Metrics)
        except AuthError as error:
            self.drops.drop(self.metrics_topic, 'auth', str(error))
            return
        if self.key is None:
            self.drops.unkeyed(self.metrics_topic, serialized)
        else:
            self.drops.passed(self.metrics_topic)
        try:
            values = read_metrics(message)
        except MessageError as error:
            self.drops.drop(self.metrics_topic, 'invalid', str(error))
            return
        wall = round(time.monotonic() - self.start, 3)
        if self.file is not None:
            for key, value in values.items():
                self.writer.writerow((wall, message.source, message.tick, message.env_steps,
                                      key, value))
            self.file.flush()
        values['_tick'] = message.tick
        self.latest[message.source] = values

    def _print_status(self):
        print(f'[{time.monotonic() - self.start:6.1f} s] '
              f'{status_line(self.latest, self.mission_steps, self.drops.total())}', flush=True)

    def close(self):
        """Close metrics.csv."""
        if self.file is not None:
            self.file.close()


def main(args=None):
    """Watch until shut down."""
    node = start_node(MonitorNode, 'monitor_node', args=args)
    if node is None:
        return 2
    executor = executor_for(node, SingleThreadedExecutor)
    try:
        if executor is not None:  # None: stopped already
            spin_until_stopped(node, executor)
    finally:
        node.close()
        stop_node(node, executor)
    return 0


if __name__ == '__main__':
    sys.exit(main())
