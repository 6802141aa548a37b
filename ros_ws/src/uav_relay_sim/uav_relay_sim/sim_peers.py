"""
What the simulator hears from its peers: graph readiness, the recorder's and trainer's reports.

``PeerWatch`` is the part of ``sim_node.SimNode`` that waits for the graph to connect (every
agent, the trainer in train mode, the recorder when recording) and for the trainer to keep
up, from the tagged Metrics reports of the recorder (``recorder/status``) and the trainer
(``trainer/progress``): a report that fails its key, comes from another source, is older
than the last one or holds a bad value is dropped and counted per topic and reason.
"""

import time

from uav_common import graph
from uav_common.node_lifecycle import CannotProgress
from uav_common.swarm_messages import MessageError, read_metrics
from uav_msgs.msg import Metrics


class GraphIncompatible(RuntimeError):
    """A peer's QoS can never match this node's on a graph topic; the text names both."""


class PeerWatch:
    """
    The simulator's view of its peers (a part of ``sim_node.SimNode``).

    It reads the node's publishers and subscriptions, mission key, drop counter, swarm
    settings and tick, and keeps the recorder's last status and the trainer's progress.
    """

    def graph_ready(self):
        """Return what the graph still lacks (empty when every peer is matched)."""
        missing = []
        for i in range(self.num_uavs):
            if self.obs_pubs[i].get_subscription_count() < 1:
                missing.append(f'uav_{i}/observation reader')
            if self.action_subs[i].get_publisher_count() < 1:
                missing.append(f'uav_{i}/action writer')
        if self.mode == 'train' and self.transition_pub.get_subscription_count() < 1:
            missing.append('transition reader (trainer)')
        if self.mode == 'baseline' and self.state_pub.get_subscription_count() < self.num_uavs:
            missing.append('world_state readers (baseline agents)')
        if self.record:
            missing += self._recorder_missing()
        return missing

    def _recorder_missing(self):
        """
        Return what the recording still lacks before tick 0 may be published.

        The recorder reports its subscriptions matched with every publisher. With the
        default topics it must hold all of them (world_state, transition, metrics, every
        agent's observation and action, and in train mode its policy), and, since DDS
        matching is not symmetric, this side's writers must see its readers too. With a
        topic list of the user's, it must hold every listed topic that has a publisher.
        """
        status = self.recorder_status
        matched = status.get('recorder/matched_topics', 0)
        if not status or status.get('recorder/unmatched_topics', 1) > 0 or not matched:
            return [f'recorder (status {status or "not heard yet"})']
        if not status.get('recorder/default_topics'):
            return []
        expected = len(graph.recorded_topics(self.num_uavs, self.mode))
        if matched < expected:
            return [f'recorder ({int(matched)}/{expected} topics matched)']
        readers = [(self.state_pub, 1 + (self.num_uavs if self.mode == 'baseline' else 0)),
                   (self.viz_pub, 1),
                   (self.transition_pub, 1 + (self.mode == 'train'))]
        readers += [(publisher, 2) for publisher in self.obs_pubs]
        return [f'{p.topic_name} recorder' for p, count in readers
                if p.get_subscription_count() < count]

    def _read_report(self, topic, serialized, source, what):
        """
        Return ``(message, values)`` of a keyed Metrics report of ``source``, or None.

        A report that fails its key, comes from another source or holds a bad value is
        dropped (and counted) here; ``what`` names it in the drop's reason.
        """
        message = self.drops.receive(self.key, topic, serialized, Metrics)
        if message is None:
            return None
        try:
            if message.source != source:
                raise MessageError(f'{what} from {message.source!r}, not the {source}')
            return message, read_metrics(message)
        except MessageError as error:
            self.drops.drop(topic, 'invalid', str(error))
            return None

    def _on_recorder_status(self, serialized):
        topic = self.recorder_status_topic
        report = self._read_report(topic, serialized, 'recorder', 'status')
        if report is None:
            return
        message, status = report
        # The recorder numbers its reports (Metrics.tick): an older one is a replay.
        if message.tick <= self.recorder_report:
            self.drops.drop(topic, 'replay', f'report {message.tick}, after report '
                            f'{self.recorder_report}')
            return
        self.recorder_report, self.recorder_status = message.tick, status

    def _on_trainer_progress(self, serialized):
        report = self._read_report(self.progress_topic, serialized, 'trainer', 'progress')
        if report is None:
            return
        try:
            values = report[1]
            learned, owed = int(values['train/learned_tick']), values['train/owed_updates']
        except KeyError as error:
            self.drops.drop(self.progress_topic, 'invalid', str(error))
            return
        self.trainer_learned_tick = max(self.trainer_learned_tick, learned)
        self.trainer_idle_at = time.monotonic() if owed == 0 else None

    def wait_for_trainer(self, executor):
        """
        Spin until the trainer has learned from tick ``tick - swarm.trainer_lag_ticks``.

        A trainer that reports nothing owed for half a second while this waits has lost
        those ticks (a restarted one): the mission goes on (counted in ``trainer_skips``).
        One that reports no progress for ``swarm.stall_timeout_s`` ends the mission.
        """
        wanted = self.tick - self.swarm.trainer_lag_ticks
        if not self.pace or self.trainer_learned_tick >= wanted:
            return
        began = time.monotonic()
        while self.trainer_learned_tick < wanted:
            now = time.monotonic()
            if self.trainer_idle_at is not None and self.trainer_idle_at - began >= 0.5:
                self.trainer_skips += 1
                break
            if now - began >= self.swarm.stall_timeout_s:
                raise CannotProgress(
                    f'the trainer learned from no tick after {self.trainer_learned_tick} for '
                    f'{now - began:.0f} s (swarm.stall_timeout_s '
                    f'{self.swarm.stall_timeout_s:g}) while tick {self.tick} waited for it '
                    f'(swarm.trainer_lag_ticks {self.swarm.trainer_lag_ticks})')
            executor.spin_once(timeout_sec=0.05)
        self.trainer_wait_s += time.monotonic() - began

    def wait_for_graph(self, executor):
        """Spin until every peer is matched; raise TimeoutError naming what is missing."""
        deadline = time.monotonic() + self.swarm.startup_timeout_s
        missing = self.graph_ready()
        while missing:
            if self.qos.failures:
                raise GraphIncompatible('; '.join(self.qos.failures))
            if time.monotonic() > deadline:
                raise TimeoutError(f'graph not connected after {self.swarm.startup_timeout_s} s;'
                                   f' missing: {", ".join(missing)}')
            executor.spin_once(timeout_sec=0.05)
            missing = self.graph_ready()
        self.phases['graph_connected'] = time.time()
        self.get_logger().info(f'graph connected: {self.num_uavs} agents'
                               + (', trainer' if self.mode == 'train' else ''))
