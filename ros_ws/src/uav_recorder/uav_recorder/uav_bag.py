"""
uav_bag: inspect, repair and replay the swarm's bags (rosbag2 v9, MCAP).

    uav_bag info RUN/bag                  # topics, types, counts, duration, files
    uav_bag recover RUN/bag               # after a crash: rebuild files and metadata.yaml
    uav_bag play RUN/bag [--rate 2] [--topics /world_state /metrics] [--no-clock]

``play`` publishes the recorded messages as they were (raw CDR) with each topic's recorded
QoS (reliability and durability; transient_local topics keep their last message latched)
and the recorded timing scaled by ``--rate``, and publishes ``/clock`` with the bag's time,
for nodes started with ``use_sim_time``. A topic whose recorded message definition is not
this build's (a bag recorded before observations, world states and metrics were tagged)
is refused, naming the fields that changed. There is no ``ros2 bag`` in these wheels; a stock
ROS 2 Jazzy ``ros2 bag info/play`` reads the same folders.
"""

import argparse
from pathlib import Path
import sys
import time

from uav_common import graph
from uav_common.bags import BagError, read_metadata, recover, unreadable


def open_reader(path, topics=None):
    """
    Return ``(reader, connections)`` of a checked bag (a rosbags AnyReader, opened).

    :raises BagError: for a bad metadata.yaml, a missing or unreadable (truncated or
        corrupt) file, naming it and pointing to ``uav_bag recover``.
    """
    from rosbags.highlevel import AnyReader
    from uav_common.bags import typestore
    read_metadata(path)
    reader = AnyReader([Path(path)], default_typestore=typestore())
    try:
        reader.open()
    except Exception as error:  # noqa: B902  (rosbags raises several kinds)
        raise unreadable(path, error) from None
    connections = [c for c in reader.connections if not topics or c.topic in topics]
    if not connections:
        reader.close()
        raise BagError(f'{path}: none of the topics {list(topics or [])} is in the bag '
                       f'(it has {sorted({c.topic for c in reader.connections})})')
    return reader, connections


def info(path):
    """Return the text of ``uav_bag info``."""
    meta = read_metadata(path)
    start = meta['starting_time']['nanoseconds_since_epoch']
    duration = meta['duration']['nanoseconds'] / 1e9
    lines = [f'bag:        {path}', f'version:    {meta["version"]} '
             f'({meta["storage_identifier"]}, ROS {meta.get("ros_distro", "?")})',
             f'files:      {", ".join(meta["relative_file_paths"])}',
             f'start:      {start / 1e9:.3f} s since epoch', f'duration:   {duration:.3f} s',
             f'messages:   {meta["message_count"]}', 'topics:']
    entries = meta['topics_with_message_count']
    width = max([len(e['topic_metadata']['name']) for e in entries] + [5])
    for entry in entries:
        topic = entry['topic_metadata']
        qos = topic['offered_qos_profiles'][0] if topic['offered_qos_profiles'] else {}
        lines.append(f'  {topic["name"].ljust(width)}  {entry["message_count"]:>7}  '
                     f'{topic["type"]}  [{qos.get("reliability", "?")}, '
                     f'{qos.get("durability", "?")}]')
    return '\n'.join(lines)


def publisher_qos(recorded):
    """Return an rclpy QoSProfile for playback from a recorded profile (a metadata map)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    latched = recorded.get('durability') == 'transient_local'
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1 if latched else 100,
        reliability=(ReliabilityPolicy.BEST_EFFORT if recorded.get('reliability') ==
                     'best_effort' else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                    else DurabilityPolicy.VOLATILE))


def play(path, rate=1.0, topics=None, clock=True, delay_s=1.0):
    """
    Publish a bag's messages with their recorded QoS and timing; return the count.

    :param delay_s: wait this long after creating the publishers (discovery) before the
        first message.
    """
    import rclpy
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock
    from uav_common.bags import changed_definition, message_class

    meta = {e['topic_metadata']['name']: e['topic_metadata']
            for e in read_metadata(path)['topics_with_message_count']}
    reader, connections = open_reader(path, topics)
    changed = sorted({f'{c.topic} ({changed_definition(c.msgtype, c.msgdef.data)})'
                      for c in connections if changed_definition(c.msgtype, c.msgdef.data)})
    if changed:
        reader.close()
        raise BagError(f'{path}: recorded with other message definitions than this build has: '
                       f'{", ".join(changed)}; its bytes there would be dropped by every '
                       f'node; play the other topics with --topics')
    rclpy.init()
    node = rclpy.create_node('player')
    publishers = {}
    for connection in connections:
        profiles = meta.get(connection.topic, {}).get('offered_qos_profiles') or [{}]
        publishers[connection.topic] = node.create_publisher(
            message_class(connection.msgtype), connection.topic, publisher_qos(profiles[0]))
    clock_pub = (node.create_publisher(Clock, '/clock', graph.qos_profile('/clock', 'writer'))
                 if clock else None)
    time.sleep(delay_s)
    count = 0
    start_wall = time.monotonic()
    first = None
    try:
        for connection, timestamp, data in reader.messages(connections=connections):
            first = timestamp if first is None else first
            wait = start_wall + (timestamp - first) / 1e9 / rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            if clock_pub is not None:
                message = Clock()
                message.clock.sec, message.clock.nanosec = divmod(timestamp, 10**9)
                clock_pub.publish(message)
            publishers[connection.topic].publish(bytes(data))
            count += 1
        for publisher in publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=5))
    finally:
        reader.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return count


def parse_args(argv):
    """Parse the command line."""
    parser = argparse.ArgumentParser(prog='uav_bag', description=__doc__.splitlines()[1])
    commands = parser.add_subparsers(dest='command', required=True)
    for name, text in (('info', 'topics, types, counts, duration'),
                       ('recover', 'rebuild a bag cut short (files and metadata.yaml)'),
                       ('play', 'publish the recorded messages again')):
        sub = commands.add_parser(name, help=text)
        sub.add_argument('bag', type=Path)
        if name == 'play':
            sub.add_argument('--rate', type=float, default=1.0, help='speed factor')
            sub.add_argument('--topics', nargs='+', help='only these topics')
            sub.add_argument('--no-clock', action='store_true', help='do not publish /clock')
            sub.add_argument('--delay', type=float, default=1.0,
                             help='seconds to wait for subscribers before the first message')
    args = parser.parse_args(argv)
    if getattr(args, 'rate', 1.0) <= 0:
        parser.error('--rate must be > 0')
    return args


def main(argv=None):
    """Run one uav_bag command; exit 2 with a message naming the problem."""
    args = parse_args(argv)
    try:
        if args.command == 'info':
            print(info(args.bag))
        elif args.command == 'recover':
            report = recover(args.bag)
            for entry in report['files']:
                note = f' (stopped: {entry["problem"]})' if entry['problem'] else ''
                print(f'{entry["file"]}: {entry["messages"]} messages{note}')
            print(f'recovered {report["messages"]} messages into {args.bag}')
        else:
            print('uav_bag: playing the recorded bytes as they are (no key needed): weights, '
                  'actions and transitions keep the tags of the mission that recorded them, so '
                  'a live mission under another key or mission id drops them', file=sys.stderr)
            count = play(args.bag, args.rate, args.topics, not args.no_clock, args.delay)
            print(f'played {count} messages from {args.bag}')
    except BagError as error:
        print(f'uav_bag: error: {error}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
