r"""
agent_node: one UAV's decentralized actor, in its own process, on its own topics only.

    agent_node --ros-args -r __ns:=/uav_2 --params-file run/config.yaml \\
        -p agent_id:=2 -p mode:=execute -p checkpoint:=models/ctde_default.pt

It subscribes to its own ``observation`` and ``policy`` (relative names, so the namespace
``/uav_<i>`` makes them ``/uav_<i>/...``) and publishes its ``action`` for every world of
the tick, tagged with the policy version it flew. Modes:

* ``train``: epsilon-greedy over the allowed actions (epsilon follows the training
  section's schedule over env steps = tick x B); weights come from the trainer.
* ``execute``: greedy (epsilon = 0) from ``checkpoint`` (a file in the published policy
  format, ``uav_agent.policy_format``: a policy file, or a training checkpoint that carries
  one; only this agent's slice is kept) or from the trainer's weights.
* ``baseline``: flies the heuristic ``policy`` (``uav_agent.baselines``); heuristics
  read global positions by definition, so this mode alone subscribes to ``world_state``.

Weights on ``policy`` (reliable + transient_local, the trainer keeps the last one: a late
or restarted agent gets the current ones at once; this reader keeps 10) are checked before
use: their mission tag (``uav_common.auth``, under ``swarm.key_file``), then
``uav_agent.policy_weights`` (shapes, finite values, digest, (epoch, version) newer than
the current ones). Observations and world states are checked the same way before the
agent acts on them: the tag on the received bytes, then its own ``agent_id``, the lengths
its header promises, and a tick newer than the newest it took (no replay of an earlier
tick; with the key nobody else can send a later one). A repeat of the observation it
answered last (the simulator sends it again when no action came) is answered with the
same action bytes again. A rejected message is counted by reason (carried in every Action
as ``dropped_messages``), the first few are logged with their topic, and the agent keeps
flying what it had. Its actions are tagged with the same key and name the observation
they answer (``Action.observation_tag``, that observation's tag).

No agent imports torch: a learned actor is a numpy MLP (``uav_agent.actor``) read from its
file without torch (``uav_agent.policy_format``), the very code an in-process evaluation
flies.
That saves several seconds of start-up on 2 cores, and torch's native teardown at exit
(about 2.5 s there).
"""

import dataclasses
import sys
import time

import uav_agent.one_blas_thread  # noqa: F401,I100  (first: numpy reads it on import)
import numpy as np  # noqa: I100
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from uav_agent.actor import Actor
from uav_agent.baselines import BASELINES, make_baseline
from uav_agent.policy_format import load_agent_actor
from uav_agent.policy_weights import check_weights, read_weights_message, WeightsRejected
from uav_agent.schedules import linear_schedule
from uav_common import graph, scheduling
from uav_common.auth import DropCounter, mission_key, sign_serialized
from uav_common.node_lifecycle import (CANNOT_PROGRESS, CANNOT_PROGRESS_TEXT, executor_for,
                                       publish, QoSWatch, spin_until_stopped,
                                       start_node, stop_node)
from uav_common.params import check, ConfigError
from uav_common.policy_interface import PolicyView
from uav_common.registry import node_parameters, node_sections
from uav_common.scenarios import model_misfit
from uav_common.swarm_messages import (action_bytes, MessageError, read_observation,
                                       read_world_state)
from uav_common.world_config import load_world_config
from uav_msgs.msg import Action, Observation, PolicyWeights, WorldState


@dataclasses.dataclass(frozen=True)
class AgentNodeParameters:
    """An agent node's own parameters (``-p agent_id:=3``)."""

    agent_id: int = 0
    """Which UAV this node flies (it runs in namespace ``uav_<agent_id>``)."""
    mode: str = 'execute'
    """train (epsilon-greedy, weights from the trainer), execute (greedy) or baseline."""
    policy: str = 'ctde'
    """baseline mode: the heuristic to fly (``uav_agent.baselines``)."""
    checkpoint: str = ''
    """A policy or checkpoint file to start from ('' for fresh weights)."""
    world_state_topic: str = '/world_state'
    """baseline mode: where the global positions come from."""

    def __post_init__(self):
        """Check the mode; a bad value is a ConfigError naming the field."""
        check(self.mode in graph.MODES, 'mode',
              f'must be one of {graph.MODES}, got {self.mode!r}')


class AgentNode(Node):
    """One UAV's actor: own observation in, own action out, own weights checked."""

    def __init__(self):
        """Read the parameters and load the actor or the baseline."""
        super().__init__('agent', automatically_declare_parameters_from_overrides=True)
        params = self.get_parameters_by_prefix('')
        own = node_parameters(params, AgentNodeParameters, 'agent')
        self.agent_id, self.mode, policy = own.agent_id, own.mode, own.policy
        checkpoint = own.checkpoint
        sections = node_sections(params)
        self.world_config, self.swarm = sections['world'], sections['swarm']
        wc, training = self.world_config, sections['training']
        if not 0 <= self.agent_id < wc.num_uavs:
            raise ConfigError(f'agent_id {self.agent_id} is outside [0, {wc.num_uavs})')
        self.scheduling = scheduling.apply_to_node(self, self.swarm.scheduling)
        self.epsilon_schedule = (training.epsilon_start, training.epsilon_end,
                                 training.epsilon_fraction * training.total_env_steps)
        self.rng = None  # the exploration draws (a numpy Generator), with the actor
        self.version = 0
        self.epoch = 0  # (epoch, version) of the weights flown; (0, 0) for none from a trainer
        self.key = mission_key(self.swarm.key_file, self.swarm.mission_id)
        self.drops = DropCounter(self.get_logger().warning, alarm=self.get_logger().error)
        self.actor = None
        self.architecture = ''
        self.baseline = None
        self.policy_name = policy
        self._make_policy(policy, checkpoint, sections)
        self.pending_obs = None
        self.newest_tick = -1  # the newest observation tick taken (older ones are replays)
        self.answered = None  # (tick, observation tag, action bytes) of the last answer
        self.newest_state_tick = -1  # the same for world states
        self.first_observation_s = None  # monotonic time of the first valid observation
        self.weights_received = 0  # PolicyWeights messages that arrived, valid or not
        self.world_states = {}
        self._create_topics(own.world_state_topic)
        if self.key is None:
            self.get_logger().warning('no swarm.key_file: what this agent reads and sends is '
                                      'NOT authenticated (any process on this domain can send '
                                      'it)')
        self.get_logger().info(f'agent {self.agent_id} ready: mode {self.mode}, policy '
                               f'{self.policy_name}'
                               + (f' from {checkpoint}' if checkpoint else '')
                               + f', scheduling {self.scheduling}')

    def _make_policy(self, policy, checkpoint, sections):
        """Build the baseline, or the actor (from ``checkpoint`` if given) and its draws."""
        wc, training = self.world_config, sections['training']
        if self.mode == 'baseline':
            if policy not in BASELINES:
                raise ConfigError(f'unknown baseline {policy!r} (known: {", ".join(BASELINES)})')
            self.baseline = make_baseline(policy, wc, sections['baselines'],
                                          seed=training.seed)
            return
        self.rng = np.random.default_rng(training.seed * 1009 + 17 + self.agent_id)
        self.policy_name = 'ctde'
        self.actor = Actor(wc.obs_dim, wc.num_actions, sections['learner'].actor_hidden)
        if checkpoint:
            self._load_checkpoint(checkpoint)
        self.architecture = self.actor.architecture

    def _create_topics(self, world_state_topic):
        """Create the action writer and the readers of this agent's inputs."""
        # The lock-step topics skip rclpy's default QoS-event handlers (one entity less in
        # every wait); the simulator's end of them is fixed in sim_node.
        # Transient-local, so a reader this writer matches late (DDS matching is not
        # symmetric: a recorder can hold this writer before this writer holds it) still
        # gets the actions already sent, up to the history of 100 kept for a slow recorder.
        self.qos = QoSWatch(self)  # an incompatible peer is logged, naming topic and policy
        self.action_pub = self.create_publisher(
            Action, 'action', graph.qos_profile('action', 'writer'),
            event_callbacks=self.qos.writer('action', f'/uav_{self.agent_id}/action'))
        # Raw bytes: the tag is checked on what came over the wire, then cdr.decode reads
        # them (half the cost of rclpy building the message).
        self.observation_topic = self.create_subscription(
            Observation, 'observation', self._on_observation,
            graph.qos_profile('observation', 'reader'),
            event_callbacks=self.qos.reader('observation', f'/uav_{self.agent_id}/observation'),
            raw=True).topic_name
        if self.baseline is not None:
            self.world_state_topic = self.create_subscription(
                WorldState, world_state_topic, self._on_world_state,
                graph.qos_profile('world_state', 'reader'), raw=True).topic_name
        else:
            # Raw bytes: the tag is checked on what came over the wire, before decoding.
            self.policy_sub = self.create_subscription(
                PolicyWeights, 'policy', self._on_weights, graph.qos_profile('policy', 'reader'),
                raw=True)

    def _load_checkpoint(self, path):
        actor, meta, trained_world = load_agent_actor(path, self.agent_id)
        trained = load_world_config(overrides=trained_world)
        wc = self.world_config
        misfit = model_misfit(meta['num_agents'], meta['obs_dim'], meta['num_actions'], wc)
        if misfit is None and trained.num_uavs != wc.num_uavs:
            misfit = f'UAVs: {trained.num_uavs} where it was trained, {wc.num_uavs} here'
        if misfit:
            raise ConfigError(f'{path}: the model does not fit this world ({misfit})')
        self.actor = actor  # this agent's slice only

    # ------------------------------------------------------------------ weights
    def _on_weights(self, serialized):
        topic = self.policy_sub.topic_name
        self.weights_received += 1
        message = self.drops.receive(self.key, topic, serialized, PolicyWeights,
                                     f'; still flying v{self.version}')
        if message is None:
            return
        try:
            if (message.architecture, message.obs_dim, message.num_actions) != (
                    self.architecture, self.actor.obs_dim, self.actor.num_actions):
                raise WeightsRejected(
                    f'weights of a {message.architecture} actor over {message.obs_dim} inputs '
                    f'and {message.num_actions} actions; this agent flies a '
                    f'{self.architecture} over {self.actor.obs_dim} and '
                    f'{self.actor.num_actions}')
            decoded = read_weights_message(message)
            check_weights(decoded, self.agent_id, (self.epoch, self.version),
                          self.actor.expected_shapes())
            candidate = Actor(self.actor.obs_dim, self.actor.num_actions, self.actor.hidden)
            candidate.load_tensors(decoded['tensors'])
        except (WeightsRejected, ValueError) as error:
            self.drops.drop(topic, 'invalid', f'rejected weights v{message.version}: {error}; '
                                              f'still flying v{self.version}')
            return
        self.actor = candidate
        self.epoch, self.version = decoded['epoch'], decoded['version']
        self.get_logger().info(f'flying weights v{self.version}')
        if self.pending_obs is not None:
            self._act(*self.pending_obs)

    # ------------------------------------------------------------------- acting
    def _on_world_state(self, serialized):
        topic = self.world_state_topic
        message = self.drops.receive(self.key, topic, serialized, WorldState)
        if message is None:
            return
        if message.tick <= self.newest_state_tick:
            self._drop_if_replay(topic, message.tick, self.newest_state_tick)
            return
        try:
            snapshot = read_world_state(message)
            if snapshot['uav_positions'].shape[1] != self.world_config.num_uavs:
                raise MessageError(f'WorldState of {snapshot["uav_positions"].shape[1]} UAVs, '
                                   f'this world has {self.world_config.num_uavs}')
        except MessageError as error:
            self.drops.drop(topic, 'invalid', str(error))
            return
        self.newest_state_tick = message.tick
        self.world_states[message.tick] = snapshot
        for tick in [t for t in self.world_states if t < message.tick - 10]:
            del self.world_states[tick]
        if self.pending_obs is not None and self.pending_obs[0].tick == message.tick:
            self._act(*self.pending_obs)

    def _drop_if_replay(self, topic, tick, newest):
        """Count a message of ``tick`` older than the ``newest`` taken as a replay."""
        if tick < newest:  # (the newest one again is a resend, not a replay)
            self.drops.drop(topic, 'replay', f'tick {tick}, after tick {newest}')

    def _on_observation(self, serialized):
        topic = self.observation_topic
        message = self.drops.receive(self.key, topic, serialized, Observation)
        if message is None:
            return
        tag = serialized[4:36]
        if message.tick <= self.newest_tick:
            answered = self.answered
            if answered is not None and answered[0] == message.tick and answered[1] == tag:
                # The simulator sent it again: its answer was lost. The same bytes again.
                publish(self, self.action_pub, answered[2])
            else:  # (the newest one again, not answered yet, is pending: not dropped)
                self._drop_if_replay(topic, message.tick, self.newest_tick)
            return
        try:
            observations, mask = read_observation(message, self.agent_id,
                                                  self.world_config.obs_dim,
                                                  self.world_config.num_actions)
        except MessageError as error:
            self.drops.drop(topic, 'invalid', str(error))
            return
        self.newest_tick = message.tick
        self.pending_obs = (message, observations, mask, bytes(tag))
        if self.first_observation_s is None:
            self.first_observation_s = time.monotonic()
        self._act(*self.pending_obs)

    def cannot_progress(self):
        """
        Return why the mission cannot go on ('' while it can).

        A training agent acts only on trainer weights: holding none valid
        ``swarm.weights_timeout_s`` after its first observation, it would leave its UAV
        hovering for the whole mission.
        """
        if (self.mode != 'train' or self.version or self.first_observation_s is None
                or time.monotonic() - self.first_observation_s < self.swarm.weights_timeout_s):
            return ''
        topic = self.policy_sub.topic_name
        return (f'no valid weights from the trainer on {topic} in '
                f'{self.swarm.weights_timeout_s:g} s: {self.weights_received} received, '
                f'{self.drops.describe(topic)}')

    def epsilon(self, tick, num_worlds):
        """Exploration rate at this tick: greedy unless training."""
        if self.mode != 'train':
            return 0.0
        start, end, duration = self.epsilon_schedule
        return linear_schedule(start, end, duration, tick * num_worlds)

    def _act(self, message, observations, mask, tag):
        if self.baseline is not None:
            state = self.world_states.get(message.tick)
            if state is None:
                return  # acts when the world state of this tick arrives
            actions = self._baseline_actions(state, observations, mask)
            if actions is None:
                return
            epsilon = 0.0
        else:
            if self.mode == 'train' and self.version == 0:
                return  # acts when the trainer's first weights arrive
            epsilon = self.epsilon(message.tick, message.num_worlds)
            actions = self.actor.explore(observations, mask, epsilon, self.rng)
        self.pending_obs = None
        # CDR written from the array, then tagged: no rclpy message is built for it.
        data = sign_serialized(self.key, action_bytes(
            message.tick, self.agent_id, actions, self.version, epsilon, self.policy_name,
            message.header.stamp.sec + message.header.stamp.nanosec * 1e-9,
            dropped_messages=self.drops.total(), observation_tag=tag), Action)
        self.answered = (message.tick, tag, data)
        publish(self, self.action_pub, data)

    def _baseline_actions(self, snapshot, observations, mask):
        b, n = snapshot['uav_positions'].shape[:2]
        if b != len(observations):
            return None  # a world state of another batch: wait for one of this tick
        full_mask = np.ones((b, n, self.world_config.num_actions), dtype=bool)
        full_mask[:, self.agent_id] = mask
        full_obs = np.zeros((b, n, self.world_config.obs_dim), dtype=np.float32)
        full_obs[:, self.agent_id] = observations
        actions = self.baseline(PolicyView(full_obs, full_mask, snapshot))
        return np.asarray(actions)[:, self.agent_id]


def main(args=None):
    """
    Spin the agent until shut down; exit 2 on a bad config or checkpoint.

    It exits 3 (CANNOT_PROGRESS) when it had no valid weights in time, the reason logged as
    one line.
    """
    node = start_node(AgentNode, 'agent_node', args=args)
    if node is None:
        return 2
    # The lock-step processes (sim, agents) spin rclpy's EventsExecutor: it dispatches each
    # message from C++ instead of rebuilding a wait set in Python on every spin, which was
    # most of a tick's CPU (uav_bench swarm measures the result).
    executor = executor_for(node, EventsExecutor)
    reason = ''

    def done():
        nonlocal reason
        reason = node.cannot_progress()
        return bool(reason)
    try:  # spin_once in a loop: its spin() never dispatched a callback here (rclpy 7.1.6)
        if executor is not None:  # None: stopped already
            spin_until_stopped(node, executor, done)
        if reason:
            node.get_logger().error(CANNOT_PROGRESS_TEXT + reason)
    finally:
        stop_node(node, executor)
    return CANNOT_PROGRESS if reason else 0


if __name__ == '__main__':
    sys.exit(main())
