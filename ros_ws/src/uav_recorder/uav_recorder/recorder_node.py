r"""
recorder_node: record the swarm's topics to a rosbag2 bag (v9, MCAP), raw CDR, nothing lost.

    recorder_node --ros-args --params-file run/config.yaml -p bag:=run/bag \\
        [-p topics:="['/transition', '/metrics']"] [-p split_max_bytes:=67108864] \\
        [-p split_max_duration_s:=0.0]

By default it records what offline training needs and what a person replays
(``uav_common.graph.recorded_topics``: transitions, world state, metrics, and every
agent's observations, actions and policy weights). Each topic is subscribed once a
publisher of it is seen, with QoS matching what the publishers offer (so transient_local
weights are latched), as raw CDR (``raw=True``: no decode/encode round trip), and stored
with those offered profiles. On SIGINT/SIGTERM it keeps taking messages until the graph
has been quiet for ``drain_quiet_s``, then closes the bag and writes ``metadata.yaml``.
"""

import dataclasses
import signal
import sys
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from uav_common import graph, scheduling
from uav_common.auth import AuthError, DropCounter, mission_key, sign_message
from uav_common.bags import BagError, message_class, qos_from_profile, SplitBagWriter
from uav_common.node_lifecycle import start_node, stop_node
from uav_common.params import ConfigError
from uav_common.registry import node_parameters, node_sections
from uav_common.swarm_messages import metrics_message
from uav_msgs.msg import Action, Metrics, Observation, PolicyWeights, Transition, WorldState

DEPTH = 1000


@dataclasses.dataclass(frozen=True)
class RecorderNodeParameters:
    """The recorder node's own parameters (``-p bag:=RUN/bag``)."""

    bag: str = ''
    """The bag folder to create (required; it must not exist)."""
    topics: tuple[str, ...] = ()
    """Topics to record (empty: ``graph.recorded_topics``, what offline training needs)."""
    drain_quiet_s: float = 0.5
    """On a stop: write on until no message came for this long."""
    split_max_bytes: int = 64 * 2**20
    """Start a new .mcap file after this many bytes."""
    split_max_duration_s: float = 0.0
    """Start a new .mcap file after this many seconds of messages (0: never)."""


def subscription_qos(offered):
    """Return a QoS that matches every offered profile: reliable/transient_local if all are."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(depth=DEPTH, history=HistoryPolicy.KEEP_LAST,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


TAGGED = (Action, Metrics, Observation, PolicyWeights, Transition, WorldState)
"""The message types that carry a mission tag (uav_common.auth)."""


class RecorderNode(Node):
    """Subscribe to the chosen topics as they appear; write every message to the bag."""

    def __init__(self):
        """Read the parameters and open the bag."""
        super().__init__('recorder', automatically_declare_parameters_from_overrides=True)
        params = self.get_parameters_by_prefix('')

        own = node_parameters(params, RecorderNodeParameters, 'recorder')
        sections = node_sections(params)
        world, swarm = sections['world'], sections['swarm']
        self.scheduling = scheduling.apply_to_node(self, swarm.scheduling)
        # With the mission key, tagged messages that fail their tag are not recorded
        # (counted, the first few logged): a bag holds the mission's own. A message equal to
        # the one before it on its topic (the simulator sending an observation again to an
        # agent that has not answered) is recorded once.
        self.key = mission_key(swarm.key_file, swarm.mission_id)
        self.drops = DropCounter(self.get_logger().warning, alarm=self.get_logger().error)
        self.previous = {}  # topic -> the bytes of the last message recorded there
        self.reports = 0  # status reports sent: each one's number is its Metrics.tick
        bag = own.bag
        if not bag:
            raise ConfigError('recorder_node needs -p bag:=PATH (a new folder)')
        known = graph.recorded_topics(world.num_uavs)
        topics = list(own.topics) or list(known)
        self.wanted = {t if t.startswith('/') else '/' + t: known.get(t) for t in topics}
        self.drain_quiet_s = own.drain_quiet_s
        self.writer = SplitBagWriter(bag, max_bytes=own.split_max_bytes,
                                     max_duration_s=own.split_max_duration_s)
        self.subscriptions_by_topic = {}
        self.last_message = time.monotonic()
        self.started = (time.monotonic(), time.process_time())
        self.default_topics = not own.topics
        self.bag_path = bag
        self.failed = None  # the OSError (e.g. disk full) that stopped the recording
        # Its status goes on a topic of its own, so it never records itself on /metrics.
        self.status_pub = self.create_publisher(
            Metrics, 'recorder/status', graph.qos_profile('recorder/status', 'writer'))
        self.get_logger().info(f'recording {len(self.wanted)} topics to {bag}, scheduling '
                               f'{self.scheduling}')

    def discover(self):
        """Subscribe to every wanted topic that has a publisher now."""
        for topic, msgtype in self.wanted.items():
            if topic in self.subscriptions_by_topic:
                continue
            publishers = self.others(topic)
            if not publishers:
                continue
            msgtype = msgtype or publishers[0].topic_type
            offered = [p.qos_profile for p in publishers]
            # One profile per publisher, as rosbag2 stores them.
            self.writer.add_topic(topic, msgtype, [qos_from_profile(p) for p in offered])
            self.subscriptions_by_topic[topic] = self.create_subscription(
                message_class(msgtype), topic, lambda data: None, subscription_qos(offered),
                raw=True)
            self.get_logger().info(f'recording {topic} ({msgtype})')

    def others(self, topic):
        """Return the publishers of ``topic`` other than this node's own."""
        me = (self.get_name(), self.get_namespace())
        return [p for p in self.get_publishers_info_by_topic(topic)
                if (p.node_name, p.node_namespace) != me]

    def report(self):
        """
        Publish on ``recorder/status`` how many wanted topics are matched and not yet.

        A topic is matched once this node's subscription is matched with every publisher of
        it; the simulator starts only when none with a publisher is unmatched.
        """
        matched = unmatched = 0
        for topic in self.wanted:
            publishers = len(self.others(topic))
            if not publishers:
                continue
            subscription = self.subscriptions_by_topic.get(topic)
            if subscription is not None and subscription.get_publisher_count() >= publishers:
                matched += 1
            else:
                unmatched += 1
        # Numbered (Metrics.tick) and tagged: the simulator takes only a newer report.
        self.reports += 1
        self.status_pub.publish(sign_message(self.key, metrics_message(
            'recorder', self.reports, 0,
            {'recorder/matched_topics': matched, 'recorder/unmatched_topics': unmatched,
             'recorder/default_topics': float(self.default_topics),
             'recorder/messages': sum(self.writer.counts.values()),
             'recorder/dropped_messages': self.drops.total()}, 0.0)))

    def take_all(self):
        """
        Write every message waiting in the subscriptions' queues; return how many.

        Messages are taken straight from each subscription (as the executor does inside),
        not one executor wake-up per message: at the swarm's top rate that costs a fraction
        of the CPU. Each gets its receive time (system clock, as ``ros2 bag record``).
        """
        taken = 0
        for topic, subscription in self.subscriptions_by_topic.items():
            while True:
                with subscription.handle:
                    result = subscription.handle.take_message(subscription.msg_type, True)
                if result is None:
                    break
                data, info = result
                if self.key is not None and subscription.msg_type in TAGGED:
                    try:
                        self.key.check(data, subscription.msg_type)
                    except AuthError as error:
                        self.drops.drop(topic, 'auth', str(error))
                        continue
                    self.drops.passed(topic)
                if data == self.previous.get(topic):
                    continue  # sent again (resent observation or world state): kept once
                self.previous[topic] = data
                self.writer.write(topic, info.get('received_timestamp') or time.time_ns(),
                                  data)
                taken += 1
        if taken:
            self.last_message = time.monotonic()
        return taken

    def run(self, stop):
        """Record until ``stop`` is non-empty; then drain until the graph is quiet."""
        next_discover = next_report = 0.0
        while not stop:
            if self.failed is not None:  # recording stopped; the mission goes on
                time.sleep(0.1)
                continue
            now = time.monotonic()
            # Graph queries cost milliseconds each: often while the graph forms, rarely once
            # messages flow (a late publisher, e.g. a trainer, is still picked up).
            recording = any(self.writer.counts.values())
            if now >= next_discover:
                self.discover()
                next_discover = now + (1.0 if recording else 0.1)
            if now >= next_report:
                self.report()
                next_report = now + (5.0 if recording else 0.3)
            try:
                if not self.take_all():
                    time.sleep(0.005)  # queues hold DEPTH messages per topic: nothing lost
            except OSError as error:  # disk full, I/O error: stop recording, say it once
                self.failed = error
                self.get_logger().error(
                    f'recording to {self.bag_path} stopped: {error.strerror or error} '
                    f'after {sum(self.writer.counts.values())} messages; the closed splits '
                    f'are whole, the open one holds what reached the disk (uav_bag recover '
                    f'{self.bag_path} once there is space); the mission goes on unrecorded')
                # Leave the graph's reliable writers nothing to wait for.
                for subscription in self.subscriptions_by_topic.values():
                    self.destroy_subscription(subscription)
                self.subscriptions_by_topic = {}
        if self.failed is not None:
            return
        deadline = time.monotonic() + 5.0  # well inside the launcher's stop timeout
        self.last_message = time.monotonic()
        try:
            while (time.monotonic() - self.last_message < self.drain_quiet_s
                   and time.monotonic() < deadline):
                if not self.take_all():
                    time.sleep(0.002)
        except OSError as error:
            self.failed = error
            self.get_logger().error(f'recording to {self.bag_path} stopped while draining: '
                                    f'{error.strerror or error}')

    def close(self):
        """Close the bag (what a full disk allows); return ``{topic: messages recorded}``."""
        try:
            self.writer.close()
        except OSError as error:
            self.get_logger().error(f'{self.bag_path}: not closed ({error.strerror or error});'
                                    f' uav_bag recover {self.bag_path} salvages it')
        return dict(self.writer.counts)


def main(args=None):
    """Record until SIGINT/SIGTERM; then drain, close the bag and write metadata.yaml."""
    stop = []
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda signum, frame: stop.append(signum))
    node = start_node(RecorderNode, 'recorder_node', (ConfigError, BagError, ValueError),
                      args=args, signal_handler_options=SignalHandlerOptions.NO)
    if node is None:
        return 2
    try:
        node.run(stop)  # no executor: it only takes messages and asks the graph
    finally:
        counts = node.close()
        wall, cpu = (now - then for now, then in zip((time.monotonic(), time.process_time()),
                                                     node.started))
        node.get_logger().info(f'bag closed: {sum(counts.values())} messages, '
                               + ', '.join(f'{t} {n}' for t, n in counts.items())
                               + f'; {node.drops.total()} dropped (bad tags)'
                               + f'; cpu {cpu:.3f} s over {wall:.3f} s')
        stop_node(node)
    return 0


if __name__ == '__main__':
    sys.exit(main())
