"""
sim_node: the world and the clock of a mission, stepped in lock step with the agents.

    sim_node --ros-args --params-file run/config.yaml -p mode:=execute -p run_dir:=run

Each tick t it publishes every agent's own observation (``uav_<i>/observation``, all B
worlds in one message) and the global state (``world_state``), waits for every agent's
action of tick t, steps the world, and publishes the transition (``transition``),
``/clock`` and, every ``swarm.metrics_period_s``, its metrics. While anyone subscribes to
``/viz/markers`` it publishes world ``viz_world`` as a MarkerArray (``viz_markers``). An
agent whose action of tick t has not come within ``swarm.action_timeout_s`` hovers (Stay
at the power level it used last; counted in ``sim/fallbacks``) and the mission goes on,
unless more than ``swarm.stall_fraction`` of the agents fall back on every tick for
``swarm.stall_timeout_s``: then it ends, naming the silent agents (exit 3).
Everything it sends goes out tagged under the mission key (``uav_common.auth``, under
``swarm.key_file``), and everything it acts on must carry the tag: the first valid action
of an agent for the current tick that names the observation sent to that agent for the
tick (``Action.observation_tag``, the tag of that Observation) is the one flown; the
recorder's status and the trainer's progress are taken from their tagged reports, in
order. A forged, replayed, duplicate or misnamed message is dropped, counted per topic
and reason (``dropped_messages`` in summary.json) and changes nothing. An agent whose
action has not come ``swarm.resend_s`` after its observation is sent the same bytes again
(a flood of a stranger can push a message out of a reader's queue); the agent answers a
repeat with its action again. Transitions carry the
unweighted reward terms; the trainer's curriculum weights them. At the end it writes
``summary.json`` (the keys of ``uav_evaluate --json``) and ``mission.npz`` (world 0's
trajectories, power, relay links and pair rates per tick, every world's throughput) into
``run_dir``.

Topics are relative to the node's namespace (the launcher starts every node at the root,
agents under ``/uav_<i>``), except ``/clock``.
"""

import dataclasses
import functools
from pathlib import Path
import sys
import time

import numpy as np
from rclpy.duration import Duration

from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from uav_common import graph
from uav_common.auth import DropCounter, mission_key, sign_message, sign_serialized
from uav_common.node_lifecycle import (CANNOT_PROGRESS, CANNOT_PROGRESS_TEXT, CannotProgress,
                                       executor_for, publish, QoSWatch, start_node,
                                       stop_node, stopped)
from uav_common.params import check, ConfigError
from uav_common.registry import node_parameters, node_sections
from uav_common.swarm_messages import (MessageError, metrics_message, observation_bytes,
                                       OBSERVATION_TAG, read_action,
                                       transition_message, world_state_message)
from uav_msgs.msg import Action, Metrics, Observation, Transition, WorldState
from uav_relay_sim.mission_log import MissionLog
from uav_relay_sim.sim_peers import GraphIncompatible, PeerWatch
from uav_relay_sim.tick_phases import TickPhases
from uav_relay_sim.viz_markers import markers_message
from uav_relay_sim.world import RelayWorld
from visualization_msgs.msg import MarkerArray


@dataclasses.dataclass(frozen=True)
class SimNodeParameters:
    """The simulator node's own parameters (``-p mode:=train``)."""

    mode: str = 'execute'
    """train (transitions to the trainer), execute (a trained policy) or baseline."""
    record: bool = False
    """A recorder runs: wait until it holds every recorded topic before tick 0."""
    run_dir: str = ''
    """Where summary.json and mission.npz go ('' for nowhere)."""
    viz_world: int = 0
    """Which of the B worlds ``/viz/markers`` draws."""

    def __post_init__(self):
        """Check the mode; a bad value is a ConfigError naming the field."""
        check(self.mode in graph.MODES, 'mode',
              f'must be one of {graph.MODES}, got {self.mode!r}')
        check(self.viz_world >= 0, 'viz_world', f'must be >= 0, got {self.viz_world}')


class SimNode(PeerWatch, Node):
    """The simulator: world, clock, lock step with the agents, transitions and metrics."""

    def __init__(self):
        """Read the parameters, build the world and the topics."""
        super().__init__('sim', automatically_declare_parameters_from_overrides=True)
        params = self.get_parameters_by_prefix('')
        own = node_parameters(params, SimNodeParameters, 'sim')
        self.mode, self.record = own.mode, own.record
        self.run_dir = Path(own.run_dir) if own.run_dir else None
        sections = node_sections(params)
        self.world_config, self.swarm = sections['world'], sections['swarm']
        wc, sc, budget = self.world_config, self.swarm, sections['training']
        self.num_uavs, self.num_worlds = wc.num_uavs, budget.num_worlds
        self.mission_ticks, self.seed = budget.mission_ticks, budget.seed
        check(own.viz_world < self.num_worlds, 'viz_world',
              f'world {own.viz_world} of {self.num_worlds} (training.num_worlds) does not exist')
        self.viz_world = own.viz_world
        self.last_info = None  # the info of the step that led to the current tick
        self.world = RelayWorld(wc, self.num_worlds)
        self.current = self.world.reset(self.seed, world_ids=np.arange(self.num_worlds))
        self.episode_start = np.ones(self.num_worlds, dtype=bool)
        # Hover fallback: Stay (move 0) at the level each UAV used last; lowest at first.
        self.last_power_level = np.zeros((self.num_worlds, wc.num_uavs), dtype=np.int64)
        self._create_topics(wc, sc)
        self._init_lock_step(wc, sc)
        # What summary.json and mission.npz are made of, allocated for the whole mission.
        self.log = MissionLog(wc, self.num_worlds, self.mission_ticks)
        self.tick_phases = TickPhases(self.mission_ticks)  # where each tick's time went
        self.version_first_seen = {}  # weight version -> wall time (s) of its first action
        self.phases = {}  # wall time (s since the epoch) of each phase of the mission

    def _create_topics(self, wc, sc):
        """Create the publishers and subscriptions (and the pacing on the trainer)."""
        # The lock-step topics skip rclpy's default QoS-event handlers and report only an
        # incompatible QoS (QoSWatch): before the mission starts one means a peer that can
        # never connect, and the simulator fails at once naming it.
        self.qos = QoSWatch(self)
        self.obs_pubs = [self.create_publisher(
            Observation, f'uav_{i}/observation', graph.qos_profile('observation', 'writer'),
            event_callbacks=self.qos.writer('observation', f'/uav_{i}/observation'))
            for i in range(wc.num_uavs)]
        # Actions are transient_local at both ends: this side seeing an agent's writer (what
        # graph_ready checks) does not mean that writer sees this reader yet (DDS matching
        # is not symmetric), and a tick-0 action sent before it does would be lost to a
        # volatile reader, stalling tick 0 for swarm.startup_timeout_s. Late ones are dropped.
        self.action_subs = [self.create_subscription(
            Action, f'uav_{i}/action', functools.partial(self._on_action, i),
            graph.qos_profile('action', 'reader'),
            event_callbacks=self.qos.reader('action', f'/uav_{i}/action'), raw=True)
            for i in range(wc.num_uavs)]  # raw: the tag is checked on the bytes received
        self.state_pub = self.create_publisher(WorldState, 'world_state',
                                               graph.qos_profile('world_state', 'writer'))
        self.viz_pub = self.create_publisher(MarkerArray, 'viz/markers',
                                             graph.qos_profile('viz/markers', 'writer'))
        self.transition_pub = self.create_publisher(
            Transition, 'transition',
            graph.qos_profile('transition', 'writer', depth=sc.transition_depth),
            event_callbacks=self.qos.writer('transition', '/transition'))
        self.metrics_pub = self.create_publisher(Metrics, 'metrics',
                                                 graph.qos_profile('metrics', 'writer'))
        self.recorder_status = {}
        if self.record:
            self.recorder_status_topic = self.create_subscription(
                Metrics, 'recorder/status', self._on_recorder_status,
                graph.qos_profile('recorder/status', 'reader'), raw=True).topic_name
        self.recorder_report = -1  # the newest status report taken (its sequence number)
        # Pacing on the trainer (swarm.trainer_lag_ticks): its latest progress report.
        self.pace = self.mode == 'train' and sc.trainer_lag_ticks > 0
        self.trainer_learned_tick, self.trainer_idle_at = -1, None
        self.trainer_wait_s, self.trainer_skips = 0.0, 0
        if self.pace:
            self.progress_topic = self.create_subscription(
                Metrics, 'trainer/progress', self._on_trainer_progress,
                graph.qos_profile('trainer/progress', 'reader'), raw=True).topic_name
        self.clock_pub = self.create_publisher(Clock, '/clock',
                                               graph.qos_profile('/clock', 'writer'))

    def _init_lock_step(self, wc, sc):
        """Start the lock step's state: tick, pending actions, counts, the mission key."""
        self.tick = 0
        self.pending = {}
        self.versions = np.zeros(wc.num_uavs, dtype=np.uint64)
        self.policy_name = ''
        self.counts = {'fallbacks': 0, 'late_actions': 0, 'bad_actions': 0}
        self.silent = []  # the agents whose action of the last tick fell back
        self.stalled_since = None  # monotonic time the current run of stalled ticks began
        self.cannot_progress = ''  # why the mission ended early, if it did
        self.fallbacks_by_agent = [0] * wc.num_uavs  # world-steps hovered, per agent
        self.key = mission_key(sc.key_file, sc.mission_id)
        if self.key is None:
            self.get_logger().warning('no swarm.key_file: what the simulator sends and reads is '
                                      'NOT authenticated (any process on this domain can send '
                                      'it)')
        self.drops = DropCounter(self.get_logger().warning, alarm=self.get_logger().error)
        # What went out this tick to each agent: its Observation's bytes (sent again to an
        # agent that has not answered in swarm.resend_s) and tag (what its action must name).
        self.sent_observations = [b''] * wc.num_uavs
        self.sent_tags = [bytes(32)] * wc.num_uavs
        self.sent_state = None
        self.counts['resent_observations'] = 0
        self.agent_drops = [0] * wc.num_uavs  # as each agent last reported it

    # ------------------------------------------------------------------- graph
    def _on_action(self, agent, serialized):
        """Take agent ``agent``'s action (the topic says who sent it, not the message)."""
        topic = self.action_subs[agent].topic_name
        message = self.drops.receive(self.key, topic, serialized, Action)
        if message is None:
            return
        if message.tick != self.tick:
            self.counts['late_actions'] += 1
            return
        if self.key is not None and serialized[OBSERVATION_TAG] != self.sent_tags[agent]:
            # Tagged by the agent, but not an answer to what this simulator sent it for the
            # tick: it read an observation from somewhere else. Never flown.
            self.drops.drop(topic, 'observation', f'an action for tick {message.tick} that '
                            'answers an observation this simulator did not send')
            return
        if agent in self.pending:  # one action per agent and tick: the first valid one
            self.drops.drop(topic, 'duplicate', f'a second action for tick {message.tick}')
            return
        self.agent_drops[agent] = int(message.dropped_messages)
        try:
            if message.agent_id != agent:
                raise MessageError(f'Action on uav_{agent}/action says agent {message.agent_id}')
            actions = read_action(message, self.num_worlds, self.world_config.num_actions)
        except MessageError as error:
            self.counts['bad_actions'] += 1
            if self.counts['bad_actions'] <= 10 or self.counts['bad_actions'] % 1000 == 0:
                self.get_logger().warning(f'dropped action {self.counts["bad_actions"]}: '
                                          f'{error}; uav_{agent} hovers this tick')
            self.pending[agent] = None  # hover now, rather than wait for the timeout
            return
        self.pending[agent] = (actions, message.policy_version, message.policy_name)

    # -------------------------------------------------------------------- tick
    def sim_time(self):
        """Return the simulated time of the current tick, in s."""
        return self.tick * self.world_config.step_duration_s

    def publish_tick(self):
        """Publish the observations (and the world state, if read) of the current tick."""
        now = self.sim_time()
        current = self.current
        for i, publisher in enumerate(self.obs_pubs):
            data = sign_serialized(self.key, observation_bytes(
                self.tick, i, current.observations[:, i], current.action_mask[:, i],
                self.episode_start, now), Observation)
            self.sent_observations[i], self.sent_tags[i] = data, data[4:36]
            publish(self, publisher, data)
        snapshot = self.sent_state = None
        if self.state_pub.get_subscription_count():
            snapshot = self.world.snapshot()
            self.sent_state = sign_message(self.key, world_state_message(
                self.tick, snapshot, self.world_config.jammer_power_w, now))
            publish(self, self.state_pub, self.sent_state)
        if self.viz_pub.get_subscription_count():  # nothing is built for nobody
            snapshot = self.world.snapshot() if snapshot is None else snapshot
            publish(self, self.viz_pub, markers_message(
                snapshot, self.viz_world, self.world_config, now, self.last_info))

    def resend_tick(self):
        """Send this tick's observation (and world state) again to every agent not heard."""
        for agent, publisher in enumerate(self.obs_pubs):
            if agent not in self.pending:
                publish(self, publisher, self.sent_observations[agent])
                self.counts['resent_observations'] += 1
        if self.sent_state is not None and self.mode == 'baseline':
            publish(self, self.state_pub, self.sent_state)

    def collect_actions(self, executor, timeout_s):
        """Spin until every agent's action of this tick is in or ``timeout_s`` passed."""
        deadline = time.monotonic() + timeout_s
        resend = time.monotonic() + self.swarm.resend_s
        while len(self.pending) < self.num_uavs:
            now = time.monotonic()
            remaining = deadline - now
            if remaining <= 0:
                break
            if now >= resend:
                self.resend_tick()
                resend = now + self.swarm.resend_s
            executor.spin_once(timeout_sec=min(remaining, resend - now))
        actions = self.last_power_level.copy()  # hover = move 0 at the last level
        self.silent = [a for a in range(self.num_uavs) if self.pending.get(a) is None]
        for agent in range(self.num_uavs):
            if self.pending.get(agent) is not None:
                chosen, version, name = self.pending[agent]
                actions[:, agent] = chosen
                self.versions[agent] = version
                self.version_first_seen.setdefault(int(version), time.time())
                self.policy_name = name or self.policy_name
            else:
                self.counts['fallbacks'] += self.num_worlds
                self.fallbacks_by_agent[agent] += self.num_worlds
        self.pending = {}
        return actions

    def check_progress(self):
        """
        Raise CannotProgress when every tick for ``swarm.stall_timeout_s`` was stalled.

        A tick is stalled when more than ``swarm.stall_fraction`` of its agents' actions
        fell back; tick 0 (the start-up wait) does not count.
        """
        if self.tick == 0 or len(self.silent) <= self.swarm.stall_fraction * self.num_uavs:
            self.stalled_since = None
            return
        now = time.monotonic()
        if self.stalled_since is None:
            self.stalled_since = now
        elif now - self.stalled_since >= self.swarm.stall_timeout_s:
            silent = ', '.join(f'uav_{a}' for a in self.silent)
            raise CannotProgress(
                f'{len(self.silent)} of {self.num_uavs} agents fell back on every tick for '
                f'{now - self.stalled_since:.0f} s (swarm.stall_timeout_s '
                f'{self.swarm.stall_timeout_s:g}), at tick {self.tick}; no action from '
                f'{silent}')

    def step(self, actions):
        """
        Step the world, publish the next tick at once, then the transition and records.

        The next observations go out before the bookkeeping of this tick, so the agents
        compute while the simulator publishes the transition and keeps its records.
        """
        before = self.current
        step = self.world.step(actions)
        snapshot = self.world.snapshot()  # before any reset: where this episode ended
        done = step.terminated | step.truncated
        self.current = self.world.reset_worlds(done) if done.any() else step
        self.episode_start = done
        self.tick += 1
        self.tick_phases.lap('world')
        # The links of this step belong to where it ended; a world just reset has none yet.
        self.last_info = None if done[self.viz_world] else step.info
        if self.tick < self.mission_ticks:
            self.publish_tick()
        self.tick_phases.lap('observations')
        applied = step.info['applied_actions']
        self.last_power_level = applied % len(self.world_config.power_levels_w)
        if self.transition_pub.get_subscription_count():
            transition = transition_message(self.tick - 1, {
                'state': before.state, 'observations': before.observations,
                'actions': applied, 'global_reward': step.global_reward,
                'individual_rewards': step.individual_rewards,
                'global_terms': step.info['global_terms'],
                'individual_terms': step.info['individual_terms'], 'next_state': step.state,
                'next_observations': step.observations, 'next_action_mask': step.action_mask,
                'terminated': step.terminated, 'truncated': step.truncated,
                'policy_versions': self.versions,
            }, self.sim_time())
            publish(self, self.transition_pub, sign_message(self.key, transition))
        self.log.add(self.tick - 1, step, snapshot, done)
        if self.clock_pub.get_subscription_count():
            clock = Clock()
            clock.clock.sec = int(self.sim_time())
            clock.clock.nanosec = int(round((self.sim_time() % 1) * 1e9))
            publish(self, self.clock_pub, clock)
        self.tick_phases.lap('bookkeeping')
        return step

    def publish_metrics(self, window):
        """Publish the metrics of the ticks since the last call."""
        ticks = max(window['ticks'], 1)
        values = {
            'sim/tick_rate_hz': window['ticks'] / max(time.monotonic() - window['start'], 1e-9),
            'sim/tick_ms_p50': (float(np.median(self.log.tick_ms[self.tick - ticks:self.tick]))
                                if self.tick else 0.0),
            'team/throughput_mbps': window['throughput'] / ticks,
            'team/collisions': window['collisions'],
            'sim/episodes': self.log.episodes,
            'sim/policy_version_min': float(self.versions.min()),
            'sim/policy_version_max': float(self.versions.max()),
            **{f'sim/{k}': v for k, v in self.counts.items()},
            'sim/dropped_messages': self.drops.total(),
            'sim/agent_dropped_messages': sum(self.agent_drops),
        }
        publish(self, self.metrics_pub, sign_message(self.key, metrics_message(
            'sim', self.tick, self.tick * self.num_worlds, values, self.sim_time())))

    def run(self, executor):
        """Fly the mission: ``training.mission_ticks`` ticks in lock step with the agents."""
        self.wait_for_graph(executor)
        window = {'ticks': 0, 'throughput': 0.0, 'collisions': 0, 'start': time.monotonic()}
        start = self.started_s = time.monotonic()
        self.phases['first_tick'] = time.time()  # tick 0's observations go out
        self.publish_tick()
        began = time.monotonic()
        self.tick_phases.start()
        for _ in range(self.mission_ticks):
            timeout = (self.swarm.startup_timeout_s if self.tick == 0
                       else self.swarm.action_timeout_s)
            self.tick_phases.row = self.tick
            actions = self.collect_actions(executor, timeout)
            self.check_progress()
            self.wait_for_trainer(executor)
            self.tick_phases.lap('actions')
            step = self.step(actions)
            now = time.monotonic()  # a tick: from its observations out to the next ones out
            self.log.tick_ms[self.tick - 1] = (now - began) * 1e3
            began = now
            window['ticks'] += 1
            window['throughput'] += float(step.info['throughput_mbps'].mean())
            window['collisions'] += int(step.info['collision'].sum())
            if time.monotonic() - window['start'] >= self.swarm.metrics_period_s:
                self.publish_metrics(window)
                window = {'ticks': 0, 'throughput': 0.0, 'collisions': 0,
                          'start': time.monotonic()}
            self.tick_phases.lap('bookkeeping')
        self.phases['last_tick'] = time.time()  # the last step done
        self.publish_metrics(window)
        wall = time.monotonic() - start
        # Reliable readers (trainer, recorder) get everything before this process exits.
        for publisher in (self.transition_pub, self.state_pub, self.metrics_pub,
                          *self.obs_pubs):
            if publisher.get_subscription_count():
                publisher.wait_for_all_acked(Duration(seconds=10))
        self.get_logger().info(f'mission done: {self.tick} ticks in {wall:.1f} s, '
                               f'{self.log.episodes} episodes, {self.counts["fallbacks"]} '
                               f'fallback actions')
        return wall

    # -------------------------------------------------------------- run folder
    def write_results(self, wall_s):
        """Write summary.json and mission.npz into the run folder."""
        if self.run_dir is None:
            return
        done = self.tick
        payload = {'policy': self.policy_name or self.mode, 'episodes': self.log.episodes,
                   'seed': self.seed, **self.log.metrics(),
                   'mode': self.mode, 'ticks': self.tick, 'num_worlds': self.num_worlds,
                   'env_steps': self.tick * self.num_worlds, 'wall_s': wall_s,
                   'ticks_per_s': self.tick / max(wall_s, 1e-9), **self.log.tick_stats(done),
                   'tick_phases_ms': self.tick_phases.summary(done),
                   'policy_versions': [int(v) for v in self.versions],
                   'fallbacks_by_agent': self.fallbacks_by_agent,
                   'dropped_messages': self.drops.counts,
                   'agent_dropped_messages': self.agent_drops,
                   'authenticated': self.key is not None,
                   'version_first_seen': {str(k): v for k, v in
                                          sorted(self.version_first_seen.items())},
                   'phases': self.phases,
                   **self.counts}
        if self.pace:
            payload.update(trainer_wait_s=self.trainer_wait_s, trainer_skips=self.trainer_skips)
        if self.cannot_progress:
            payload['cannot_progress'] = self.cannot_progress
        self.log.write(self.run_dir, payload, done, self.world.jammers)


def main(args=None):
    """
    Run one mission; exit 0 when it completed, 1 on a timeout, 2 on a bad config.

    It exits 3 (CANNOT_PROGRESS) when its ticks kept falling back or the trainer stopped
    learning, the reason logged as one line.
    """
    node = start_node(SimNode, 'sim_node', (ConfigError, ValueError), args=args)
    if node is None:
        return 2
    # The lock-step processes (sim, agents) spin rclpy's EventsExecutor: it dispatches each
    # message from C++ instead of rebuilding a wait set in Python on every spin, which was
    # most of a tick's CPU (uav_bench swarm measures the result).
    executor = executor_for(node, EventsExecutor)
    status = 0
    try:
        if executor is None:  # stopped already
            raise KeyboardInterrupt
        wall = node.run(executor)
        node.write_results(wall)
    except (TimeoutError, GraphIncompatible) as error:
        node.get_logger().error(str(error))
        status = 1
    except CannotProgress as error:
        node.get_logger().error(CANNOT_PROGRESS_TEXT + str(error))
        node.cannot_progress = str(error)
        if node.log.episodes:  # what was flown so far is kept
            node.write_results(time.monotonic() - node.started_s)
        status = CANNOT_PROGRESS
    except BaseException as error:  # noqa: B902  (a stop, or raised again)
        if not stopped(error, node):
            raise
        node.get_logger().info(f'stopped at tick {node.tick}')
        status = 130
    finally:
        stop_node(node, executor)
    return status


if __name__ == '__main__':
    sys.exit(main())
