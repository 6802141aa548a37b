"""
trainer_node: the centralized half of CTDE (transitions in, each agent's weights out).

    trainer_node --ros-args --params-file run/config.yaml -p run_dir:=run

It alone sees the global state. Every ``transition`` (one per tick, all B worlds) goes into
the one learning path of ``uav_train`` (``uav_trainer.learning.LearningCore``: prioritized
replay, curriculum, ``training.update_to_data_ratio`` updates per env step once
``training.learning_starts`` are stored). The main thread pays what is owed while the
executor keeps receiving in another thread, so the simulator's loop never waits for learning
(``transition`` is reliable keep_last: a trainer more than ``swarm.transition_depth``
ticks behind loses the oldest, counted in ``train/lost_ticks``). On ``trainer/progress`` it
reports the last tick it has learned from (every update owed for it paid), on which the
simulator paces itself (``swarm.trainer_lag_ticks``). After every
``swarm.weights_every_updates`` updates it publishes each agent's actor on
``uav_<i>/policy`` (float32 tensors, its epoch and a monotonic version, a sha256 digest;
reliable + transient_local, depth 1); started from one of its checkpoints it goes on from
the version saved there. Its epoch is its start time (ns), so even a trainer restarted
without a checkpoint publishes weights the agents take as newer. Transitions must carry the
mission's tag and a tick newer than the last one taken (``uav_common.auth``): a forged or
replayed one is dropped, counted (``train/dropped_messages``) and never learned from; the
weights, its metrics and its progress reports go out tagged with the same key. It
checkpoints every ``training.checkpoint_every`` env steps and on a stop, publishes its
losses and versions on ``metrics``, and after the last tick
(``training.mission_ticks``, or when the simulator has left) finishes the owed updates,
writes ``policy.pt`` and exits.
"""

import collections
import contextlib
import dataclasses
import json
import math
from pathlib import Path
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
import torch
from uav_agent.actor import architecture_name
from uav_agent.policy_format import POLICY_FORMAT, policy_of
from uav_agent.policy_weights import weights_message
from uav_common import graph, scheduling
from uav_common.auth import AuthError, DropCounter, mission_key, open_message, sign_message
from uav_common.node_lifecycle import executor_for, publish, start_node, stop_node, stopped
from uav_common.params import config_to_params
from uav_common.registry import node_parameters, node_sections
from uav_common.swarm_messages import MessageError, metrics_message, read_transition
from uav_msgs.msg import Metrics, PolicyWeights, Transition
from uav_trainer.checkpoint_io import load_checkpoint, save_atomic
from uav_trainer.checkpoints import CHECKPOINT_FORMATS, checkpoint_payload, load_core
from uav_trainer.learning import LearningCore, resolve_device
from uav_trainer.policy_file import save_policy


@dataclasses.dataclass(frozen=True)
class TrainerNodeParameters:
    """The trainer node's own parameters (``-p run_dir:=RUN``)."""

    run_dir: str = ''
    """Where checkpoints and the trained policy go ('' for nowhere)."""
    checkpoint: str = ''
    """A checkpoint (or policy) to start from ('' for fresh networks)."""
    resume: bool = False
    """The checkpoint is this mission's own (a respawned trainer): go on with its counters,
    replay, curriculum and version sequence instead of starting a new budget; the ticks it
    did not keep (sent while it was down, or received after its last checkpoint) are
    counted in ``lost_ticks``."""
    mission_over: bool = False
    """The simulator has already finished (a trainer respawned after the last tick): pay
    the owed updates, write the results and exit without waiting for ticks."""


class TrainerNode(Node):
    """Replay, critic, actors and learner; a receiving thread; weights and metrics out."""

    def __init__(self):
        """Read the parameters; build the learner (optionally from a checkpoint)."""
        super().__init__('trainer', automatically_declare_parameters_from_overrides=True)
        params = self.get_parameters_by_prefix('')
        own = node_parameters(params, TrainerNodeParameters, 'trainer')
        self.run_dir = Path(own.run_dir) if own.run_dir else None
        if self.run_dir is not None:
            self.run_dir.mkdir(parents=True, exist_ok=True)
        checkpoint = own.checkpoint
        self.sections = node_sections(params)
        wc, self.config = self.sections['world'], self.sections['training']
        self.learner_config, self.swarm = self.sections['learner'], self.sections['swarm']
        # Before the learner: torch's threads, started later, inherit the policy.
        self.scheduling = scheduling.apply_to_node(self, self.swarm.scheduling)
        self.get_logger().info(f'scheduling {self.scheduling}')
        self.world_config = wc
        self.device = resolve_device(self.config.device)
        self.core = LearningCore(wc, self.learner_config, self.config,
                                 self.sections['curriculum'], device=self.device)
        self.learner, self.replay = self.core.learner, self.core.replay
        self.version = 0
        self.last_tick = -1
        self.lost_ticks = 0
        self.received_ticks = 0
        self.epoch = time.time_ns()
        self.key = mission_key(self.swarm.key_file, self.swarm.mission_id)
        if self.key is None:
            self.get_logger().warning('no swarm.key_file: weights and transitions are NOT '
                                      'authenticated (any process on this domain can send them)')
        self.drops = DropCounter(self.get_logger().warning)
        if checkpoint:
            self._load(checkpoint, own.resume)
        self.last_received_tick = self.last_tick
        self.lock = threading.Lock()  # learner statistics, shared with the metrics timer
        self.updates_since_push = 0
        self.finished = threading.Event()
        if own.mission_over:
            self.finished.set()
        self.inbox = collections.deque()
        self.arrived = threading.Event()
        self.last_receive = time.monotonic()
        self.sim_seen = False
        self.torch_threads = torch.get_num_threads()
        self.reported = None  # the (learned tick, owed) last published on trainer/progress
        self._create_topics(wc.num_uavs)
        self.next_checkpoint = (self.env_steps // self.config.checkpoint_every + 1
                                ) * self.config.checkpoint_every
        self.last_checkpoint_s = time.monotonic()
        self.checkpointed_env_steps = self.env_steps
        self.publish_weights()

    def _create_topics(self, num_uavs):
        """Create the weights, metrics and progress writers, the transition reader, the timer."""
        self.weight_pubs = [self.create_publisher(PolicyWeights, f'uav_{i}/policy',
                                                  graph.qos_profile('policy', 'writer'))
                            for i in range(num_uavs)]
        self.metrics_pub = self.create_publisher(
            Metrics, 'metrics', graph.qos_profile('metrics', 'writer'))
        self.progress_pub = self.create_publisher(
            Metrics, 'trainer/progress', graph.qos_profile('trainer/progress', 'writer'))
        self.transition_sub = self.create_subscription(
            Transition, 'transition', self._on_transition,
            graph.qos_profile('transition', 'reader', depth=self.swarm.transition_depth),
            raw=True)  # the tag is checked on the bytes received
        self.create_timer(self.swarm.metrics_period_s, self.publish_metrics)

    def _load(self, path, resume=False):
        payload = load_checkpoint(path)
        if payload['format'] in CHECKPOINT_FORMATS:
            own = payload.get('source') == 'trainer_node'
            if resume and not own:
                raise ValueError(f'{path}: resume needs a checkpoint of trainer_node')
            try:
                load_core(self.core, payload, replay=own)
            except KeyError as error:
                raise ValueError(f'{path}: not a checkpoint of this version (no {error})') \
                    from None
            if resume:  # this mission's own checkpoint: go on counting where it was
                self.last_tick = int(payload['last_tick'])
                self.received_ticks = int(payload['received_ticks'])
                self.lost_ticks = int(payload['lost_ticks'])
            else:
                # A mission is a new budget (the launcher sets training.total_env_steps to
                # it): keep the networks, optimizers and (a trainer_node's own) replay, but
                # count env steps, owed updates, the target clock and the curriculum anew.
                self.core.restart_counting()
            # Go on from the version agents of that run hold: older ones are refused.
            self.version = int(payload.get('weights_version', 0))
        elif payload['format'] == POLICY_FORMAT:
            actors = policy_of(payload, path)['actors']
            self.learner.actors.load_state_dict(actors)
            self.learner.target_actors.load_state_dict(actors)
        else:
            raise ValueError(f'{path}: holds no actors ({payload["format"]})')
        self.get_logger().info(f'starting from {path}'
                               + (f' (resuming after tick {self.last_tick})' if resume else ''))

    # ------------------------------------------------------------------- data in
    def _on_transition(self, serialized):
        """Check and decode a tick's transitions, hand them to the learner (receiver thread)."""
        wc = self.world_config
        topic = self.transition_sub.topic_name
        try:
            message = open_message(self.key, serialized, Transition)
        except AuthError as error:
            self.drops.drop(topic, 'auth', str(error))
            return
        if message.tick <= self.last_received_tick:
            self.drops.drop(topic, 'replay', f'tick {message.tick} after tick '
                                             f'{self.last_received_tick}')
            return
        try:
            batch = read_transition(message, wc.num_uavs, wc.state_dim, wc.obs_dim,
                                    wc.num_actions)
        except MessageError as error:
            self.drops.drop(topic, 'invalid', str(error))
            return
        self.last_received_tick = message.tick
        # The decoded arrays are read-only views of the received bytes: the learner's own.
        batch = {k: np.array(v) for k, v in batch.items()}
        self.inbox.append((message.tick, batch))  # a deque: no lock, never waits
        self.last_receive = time.monotonic()
        self.arrived.set()

    def _ingest(self):
        """
        Move every received tick into the replay (main thread: it alone mutates them).

        What is queued goes in one ``LearningCore.add_ticks``, so that draining the queue
        costs less than the ticks take to arrive and the learner gets its turn in between.
        """
        batches = []
        while self.inbox:
            tick, batch = self.inbox.popleft()
            self.received_ticks += 1
            if tick > self.last_tick + 1:
                self.lost_ticks += tick - self.last_tick - 1
            self.last_tick = max(self.last_tick, tick)
            batches.append({**batch, 'actions': batch['actions'].astype(np.int64)})
        if batches:
            with self.lock:
                self.core.add_ticks(batches)
        if self.last_tick + 1 >= self.config.mission_ticks:
            self.finished.set()

    # --------------------------------------------------------------- learning
    @property
    def env_steps(self):
        """Environment steps received so far."""
        return self.core.env_steps

    def _simulator_left(self):
        """
        Return True once the simulator's writer has come and gone and nothing is queued.

        The simulator waits for its transitions to be acknowledged before it exits, but
        acknowledged messages may still sit in this reader's queue: so the graph must also
        have been quiet for a second with nothing left in the inbox.
        """
        writers = self.transition_sub.get_publisher_count()
        self.sim_seen = self.sim_seen or writers > 0
        return (self.sim_seen and writers == 0 and not self.inbox
                and time.monotonic() - self.last_receive > 1.0)

    def _share_cores(self):
        """
        Learn on one thread while ticks arrive, on all cores once the mission is over.

        While the simulator runs, the learner shares the cores with it and the agents, and
        torch's thread pool then waits on descheduled threads (a few updates per second
        instead of a hundred here); alone, it is fastest on all of them.
        """
        busy = time.monotonic() - self.last_receive < 0.5
        threads = 1 if busy else self.torch_threads
        if threads != torch.get_num_threads():
            torch.set_num_threads(threads)

    def learned_tick(self):
        """
        Return the last tick whose owed updates are all paid (the simulator paces on it).

        The updates owed for the newest ticks are ``update_to_data_ratio`` x B each, so the
        ones still owed belong to the last ``ceil(owed / per tick)`` ticks received.
        """
        per_tick = self.config.update_to_data_ratio * self.config.num_worlds
        return self.last_tick - math.ceil(self.core.owed / per_tick - 1e-9)

    def report_progress(self, force=False):
        """Publish the learned tick and the owed updates when they changed (or ``force``)."""
        progress = (self.learned_tick(), self.core.owed)
        if progress == self.reported and not force:
            return
        self.reported = progress
        publish(self, self.progress_pub, sign_message(self.key, metrics_message(
            'trainer', max(self.last_tick, 0), self.env_steps,
            {'train/learned_tick': progress[0], 'train/owed_updates': progress[1]}, 0.0)))

    def learn(self, keep_going):
        """
        Pay the owed updates until the last tick is learned from or ``keep_going()`` fails.

        Runs in the main thread while the executor receives in another one: torch's
        intra-op threads serve only the main thread here (a learner in a worker thread ran
        single-threaded, at half the speed). The receiver only queues decoded ticks, so
        it never waits for an update.

        :return: True if training completed, False if it was stopped.
        """
        while True:
            self._ingest()
            if not keep_going():
                return False
            self.report_progress(force=self.core.owed == 0)
            if self.core.owed == 0:
                if self.finished.is_set():
                    return True
                if self._simulator_left():
                    self.get_logger().warning(
                        f'the simulator left after tick {self.last_tick}; finishing '
                        f'({self.unreceived_ticks} ticks of the mission never received)')
                    self.finished.set()
                    continue
                self._checkpoint_if_due()  # ticks stored before learning starts count too
                self.arrived.wait(0.1)
                self.arrived.clear()
                continue
            self._share_cores()
            with self.lock:
                self.core.learn_one()
            self.updates_since_push += 1
            if self.updates_since_push >= self.swarm.weights_every_updates:
                self.updates_since_push = 0
                self.publish_weights()
            self._checkpoint_if_due()

    def _checkpoint_if_due(self):
        """
        Checkpoint when ``training.checkpoint_every`` env steps or ``checkpoint_period_s`` passed.

        The wall-time period (``swarm.checkpoint_period_s``) counts only when new data came
        since the last checkpoint: a crashed trainer loses at most that much work.
        """
        by_steps = self.env_steps >= self.next_checkpoint
        by_time = (time.monotonic() - self.last_checkpoint_s >= self.swarm.checkpoint_period_s
                   and self.env_steps != self.checkpointed_env_steps)
        if by_steps or by_time:
            while self.next_checkpoint <= self.env_steps:
                self.next_checkpoint += self.config.checkpoint_every
            self.save_checkpoint(keep_step=by_steps)

    def publish_weights(self):
        """Publish every agent's actor as version + 1."""
        actors = self.learner.actors
        with self.lock:
            slices = [actors.agent_tensors(i) for i in range(actors.num_agents)]
            self.version += 1
            version = self.version
        architecture = architecture_name(actors.hidden)
        published = time.time()  # before building and tagging: push latency includes them
        for agent, (publisher, tensors) in enumerate(zip(self.weight_pubs, slices)):
            # Each agent's message goes out as soon as it is tagged.
            publish(self, publisher, sign_message(self.key, weights_message(
                agent, version, architecture, actors.obs_dim, actors.num_actions,
                {k: v.cpu().numpy() for k, v in tensors.items()}, epoch=self.epoch)))
        if self.run_dir is not None:  # for the weight-push latency (uav_bench swarm)
            path = self.run_dir / 'weights.csv'
            new = not path.exists()
            with open(path, 'a') as f:
                f.write(('version,published_wall_s\n' if new else '')
                        + f'{version},{published:.6f}\n')

    # ---------------------------------------------------------------- outputs
    def publish_metrics(self):
        """Publish the learner's statistics since the last call."""
        with self.lock:
            values, _ = self.core.take_window()
            values.update({'train/owed_updates': self.core.owed,
                           'train/weights_version': self.version,
                           'train/replay_size': len(self.replay),
                           'train/lost_ticks': self.lost_ticks,
                           'train/dropped_messages': self.drops.total()})
            tick, env_steps = self.last_tick, self.env_steps
        values = {k: v for k, v in values.items() if v == v}  # NaN: nothing to report yet
        publish(self, self.metrics_pub, sign_message(self.key, metrics_message(
            'trainer', max(tick, 0), env_steps, values, 0.0)))

    def save_checkpoint(self, keep_step=True):
        """
        Write checkpoints/step_<n>.pt and latest.pt atomically; return the path written.

        :param keep_step: False for a checkpoint of ``swarm.checkpoint_period_s``: it
            replaces latest.pt only (each holds the replay, ~0.65 GB in the release's
            configuration: one a minute kept 30 GB of them over a full-budget mission).
        """
        if self.run_dir is None:
            return None
        with self.lock:
            version = self.version
        # The main thread alone changes the learning core (and saves), so no copy is needed.
        payload = checkpoint_payload(self.core, self.sections, {
            'source': 'trainer_node', 'weights_version': version, 'last_tick': self.last_tick,
            'received_ticks': self.received_ticks, 'lost_ticks': self.lost_ticks})
        folder = self.run_dir / 'checkpoints'
        path = folder / (f'step_{payload["env_steps"]:09d}.pt' if keep_step else 'latest.pt')
        save_atomic(payload, path)
        if keep_step:
            save_atomic(payload, folder / 'latest.pt')
        self.last_checkpoint_s = time.monotonic()
        self.checkpointed_env_steps = payload['env_steps']
        self.get_logger().info(f'checkpoint {path}')
        return path

    @property
    def unreceived_ticks(self):
        """
        Return the mission's ticks after the last one received (``training.mission_ticks``).

        Missed while this trainer was down if the mission flew them (a trainer respawned
        after the mission's end, or while its last ticks went out), never flown if the
        mission was cut short: the simulator's ``summary.json`` says which. 0 normally.
        """
        return max(0, self.config.mission_ticks - 1 - self.last_tick)

    def write_summary(self):
        """Write trainer_summary.json: what was received, lost, dropped and learned."""
        if self.run_dir is None:
            return
        payload = {'received_ticks': self.received_ticks, 'lost_ticks': self.lost_ticks,
                   'unreceived_ticks': self.unreceived_ticks,
                   'last_tick': self.last_tick, 'env_steps': self.env_steps,
                   'updates': self.learner.updates, 'weights_version': self.version,
                   'epoch': self.epoch, 'dropped_messages': self.drops.counts,
                   'authenticated': self.key is not None}
        path = self.run_dir / 'trainer_summary.json'
        path.with_suffix('.tmp').write_text(json.dumps(payload, indent=2) + '\n')
        path.with_suffix('.tmp').replace(path)

    def finish(self):
        """Write policy.pt (small, first), the last checkpoint; publish the last weights."""
        if self.run_dir is not None:
            save_policy(self.run_dir / 'policy.pt', self.learner.actors,
                        config_to_params(self.world_config),
                        extra={'env_steps': self.env_steps, 'source': 'trainer_node',
                               'weights_version': self.version})
        self.save_checkpoint()
        self.write_summary()
        with contextlib.suppress(Exception):  # the context may be shut down by a signal
            self.publish_weights()
            self.publish_metrics()


def spin(executor, node):
    """
    Receive (transitions, timers) until the context is shut down.

    A SIGINT shuts the context down from rclpy's signal handler while this thread may be
    between two waits: the next wait set then fails with an RCLError, which is the stop.
    """
    try:
        executor.spin()
    except BaseException as error:  # noqa: B902  (KeyboardInterrupt included)
        if not stopped(error, node):
            raise


def main(args=None):
    """Train until the mission's last tick is learned from; exit 2 on a bad config."""
    node = start_node(TrainerNode, 'trainer_node', args=args)
    if node is None:
        return 2
    executor = executor_for(node, SingleThreadedExecutor)
    receiver = threading.Thread(target=spin, args=(executor, node), name='receiver', daemon=True)
    status = 0
    try:
        if executor is None:  # stopped already
            raise KeyboardInterrupt
        receiver.start()
        if node.learn(keep_going=lambda: rclpy.ok() and receiver.is_alive()):
            node.get_logger().info(f'training done: {node.env_steps} env steps, '
                                   f'{node.learner.updates} updates, weights v{node.version}')
        else:
            raise KeyboardInterrupt
    except KeyboardInterrupt:  # rclpy's handler shuts down, then Python's raises this
        node.get_logger().info('stopped; saving what was trained')
        status = 130
    except Exception as error:  # noqa: B902  (reported, saved, then a non-zero exit)
        node.get_logger().error(f'learner failed: {type(error).__name__}: {error}')
        status = 1
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)  # nothing changes the learner while it is saved
            receiver.join(timeout=2.0)
        node.finish()
        time.sleep(0.2)  # let the last weights and metrics leave
        stop_node(node)
    return status


if __name__ == '__main__':
    sys.exit(main())
