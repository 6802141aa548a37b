"""
Mission bags: rosbag2 (version 9 metadata, MCAP storage) written and read with ``rosbags``.

A bag is a folder: ``metadata.yaml`` and one MCAP file per split (``<bag>_<k>.mcap``), as
``ros2 bag record`` leaves it, so a stock ROS 2 Jazzy (``ros2 bag info/play``) and Foxglove
read it. Each MCAP file embeds the ``uav_msgs`` definitions with all their dependencies
(``ros2msg`` schemas) and each topic's offered QoS; ``metadata.yaml`` lists every topic with
its type, QoS profiles (a list of maps with string enums) and ``type_description_hash``
(RIHS01, the same hash ROS computes; a test checks it against the build's).

Splits: ``SplitBagWriter`` closes a split once it holds ``max_bytes`` of messages or spans
``max_duration_s``; a closed split is a complete MCAP file. The open split is written in
1 MiB chunks, so after a SIGKILL at most its last chunk is lost; ``recover`` rebuilds
readable files and ``metadata.yaml`` from what is on disk. Pure: no rclpy.
"""

import functools
import os
from pathlib import Path
import shutil
import struct

from mcap.exceptions import McapError
from mcap.stream_reader import StreamReader
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml

BAG_VERSION = 9
SPLIT_PREFIX = '.split_'


class BagError(ValueError):
    """A bag cannot be read or used; the message names the file and the problem."""


def unreadable(path, error):
    """Return the BagError for a bag whose files rosbags cannot read (cut short, corrupt)."""
    return BagError(f'{path} ({", ".join(p.name for p in sorted(Path(path).glob("*.mcap")))}):'
                    f' cannot be read ({type(error).__name__}: {error}); if the recording was '
                    f'cut short, try: uav_bag recover {path}')


def message_class(msgtype):
    """Return the generated Python class of ``'pkg/msg/Name'``."""
    package, _, name = msgtype.split('/')
    module = __import__(f'{package}.msg', fromlist=[name])
    return getattr(module, name)


def uav_msgs_dir():
    """Return the installed ``share/uav_msgs/msg`` folder (the .msg files)."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        folder = Path(prefix) / 'share' / 'uav_msgs' / 'msg'
        if folder.is_dir():
            return folder
    raise BagError('uav_msgs is not on AMENT_PREFIX_PATH: source scripts/env.sh first')


@functools.lru_cache(maxsize=None)
def typestore():
    """Return the ROS 2 Jazzy type store with every uav_msgs type registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(uav_msgs_dir().glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'uav_msgs/msg/{path.stem}'))
    store.register(types)
    return store


def top_level_fields(msgdef):
    """Return the field names of the first message of a ``ros2msg`` definition text."""
    fields = []
    for line in msgdef.split('\n'):
        line = line.split('#', 1)[0].strip()
        if line.startswith('==='):
            break  # the nested definitions follow
        parts = line.split()
        if len(parts) >= 2 and '=' not in parts[1] and '=' not in parts[0]:
            fields.append(parts[1])
    return fields


def changed_definition(msgtype, recorded_msgdef):
    """
    Return how the build's ``msgtype`` differs from a bag's definition of it ('' if not).

    E.g. ``'uav_msgs/msg/Observation: auth_tag added'`` for an Observation recorded before
    observations were tagged: its bytes are not what this build's readers decode.
    """
    if not recorded_msgdef or not msgtype.startswith('uav_msgs/'):
        return ''
    recorded = top_level_fields(recorded_msgdef)
    current = list(message_class(msgtype).get_fields_and_field_types())
    if recorded == current:
        return ''
    added = [f for f in current if f not in recorded]
    removed = [f for f in recorded if f not in current]
    parts = ([f'{", ".join(added)} added'] if added else []) + (
        [f'{", ".join(removed)} removed'] if removed else []) or ['fields reordered']
    return f'{msgtype}: {"; ".join(parts)}'


def _time(nanoseconds):
    nanoseconds = min(int(nanoseconds), 2**63 - 1)
    return QosTime(nanoseconds // 10**9, nanoseconds % 10**9)


def qos_from_profile(profile):
    """
    Return a rosbags Qos from an rclpy QoSProfile (matched by policy names, not imported).

    :param profile: ``rclpy.qos.QoSProfile`` (e.g. ``TopicEndpointInfo.qos_profile``).
    """
    return Qos(QosHistory[profile.history.name], int(profile.depth),
               QosReliability[profile.reliability.name], QosDurability[profile.durability.name],
               _time(profile.deadline.nanoseconds), _time(profile.lifespan.nanoseconds),
               QosLiveliness[profile.liveliness.name],
               _time(profile.liveliness_lease_duration.nanoseconds),
               bool(profile.avoid_ros_namespace_conventions))


class SplitBagWriter:
    """A rosbag2 v9 MCAP bag written split by split; ``close`` writes metadata.yaml."""

    def __init__(self, path, max_bytes=256 * 2**20, max_duration_s=0.0):
        """
        Create the bag folder (it must not exist).

        :param max_bytes: close a split once its messages add up to this (0: no limit).
        :param max_duration_s: close a split once it spans this much time (0: no limit).
        :raises BagError: if the folder exists.
        """
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path}: exists already; a bag is never overwritten')
        self.path.mkdir(parents=True)
        self.max_bytes, self.max_duration_ns = int(max_bytes), int(max_duration_s * 1e9)
        self.topics = {}  # topic -> (type, [Qos])
        self.splits = []  # metadata of closed splits
        self.writer = None
        self.connections = {}
        self.counts = {}  # topic -> messages recorded, over all splits
        self._open_split()

    def _open_split(self):
        index = len(self.splits)
        self.split_dir = self.path / f'{SPLIT_PREFIX}{index}'
        self.writer = Writer(self.split_dir, version=BAG_VERSION,
                             storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = {}
        self.split_bytes, self.split_start = 0, None
        for topic, (msgtype, qos) in self.topics.items():
            self._connect(topic, msgtype, qos)

    def _connect(self, topic, msgtype, qos):
        self.connections[topic] = self.writer.add_connection(
            topic, msgtype, typestore=typestore(), offered_qos_profiles=qos)

    def add_topic(self, topic, msgtype, qos_profiles):
        """Register a topic with its type and the QoS profiles its publishers offer."""
        if topic in self.topics:
            raise BagError(f'{self.path}: topic {topic} added twice')
        self.topics[topic] = (msgtype, list(qos_profiles))
        self.counts[topic] = 0
        self._connect(topic, msgtype, list(qos_profiles))

    def write(self, topic, timestamp_ns, data):
        """Append one serialized (CDR) message; split first if the open split is full."""
        if self.split_start is not None and (
                (self.max_bytes and self.split_bytes >= self.max_bytes)
                or (self.max_duration_ns
                    and timestamp_ns - self.split_start >= self.max_duration_ns)):
            self._close_split()
            self._open_split()
        if self.split_start is None:
            self.split_start = timestamp_ns
        self.writer.write(self.connections[topic], int(timestamp_ns), data)
        self.split_bytes += len(data)
        self.counts[topic] += 1

    def _close_split(self):
        self.writer.close()
        index = len(self.splits)
        target = self.path / f'{self.path.name}_{index}.mcap'
        source, = self.split_dir.glob('*.mcap')
        info = yaml.safe_load((self.split_dir / 'metadata.yaml').read_text())
        source.replace(target)
        shutil.rmtree(self.split_dir)
        info = info['rosbag2_bagfile_information']
        self.splits.append({'path': target.name, 'info': info})

    def close(self):
        """Close the open split and write metadata.yaml; return the bag's path."""
        self._close_split()
        write_metadata(self.path, self.splits)
        return self.path


def write_metadata(path, splits):
    """
    Write ``metadata.yaml`` (rosbag2 version 9) for the split files of a bag.

    :param splits: ``[{'path': file name, 'info': that file's rosbag2_bagfile_information}]``
        in order (as rosbags writes it for a one-file bag).
    """
    topics = {}
    files = []
    starts, ends = [], []
    for split in splits:
        info = split['info']
        start = info['starting_time']['nanoseconds_since_epoch']
        duration = info['duration']['nanoseconds']
        if info['message_count']:
            starts.append(start)
            ends.append(start + duration)
        files.append({'path': split['path'], 'starting_time': {'nanoseconds_since_epoch': start},
                      'duration': {'nanoseconds': duration},
                      'message_count': info['message_count']})
        for entry in info['topics_with_message_count']:
            name = entry['topic_metadata']['name']
            if name not in topics:
                topics[name] = {'topic_metadata': entry['topic_metadata'], 'message_count': 0}
            topics[name]['message_count'] += entry['message_count']
    start = min(starts) if starts else 0
    metadata = {'rosbag2_bagfile_information': {
        'version': BAG_VERSION, 'storage_identifier': 'mcap',
        'relative_file_paths': [f['path'] for f in files],
        'duration': {'nanoseconds': (max(ends) - start) if ends else 0},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f['message_count'] for f in files),
        'topics_with_message_count': list(topics.values()),
        'compression_format': '', 'compression_mode': '', 'files': files,
        'custom_data': None, 'ros_distro': 'jazzy'}}
    tmp = Path(path) / 'metadata.yaml.tmp'
    tmp.write_text(yaml.safe_dump(metadata, sort_keys=False))
    tmp.replace(Path(path) / 'metadata.yaml')


# ------------------------------------------------------------------------------ reading


def read_metadata(path):
    """
    Return a bag's ``rosbag2_bagfile_information``, checked.

    :raises BagError: naming the file: no bag, no or malformed metadata.yaml (pointing to
        ``uav_bag recover``), another rosbag2 version, a listed file missing.
    """
    path = Path(path)
    meta_path = path / 'metadata.yaml'
    if not path.is_dir():
        raise BagError(f'{path}: no such bag folder')
    if not meta_path.exists():
        raise BagError(f'{meta_path}: missing (the recording did not close cleanly?); '
                       f'rebuild it with: uav_bag recover {path}')
    try:
        info = yaml.safe_load(meta_path.read_text())['rosbag2_bagfile_information']
        version = int(info['version'])
        files = list(info['relative_file_paths'])
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as error:
        raise BagError(f'{meta_path}: not rosbag2 metadata ({error}); rebuild it with: '
                       f'uav_bag recover {path}') from None
    if version != BAG_VERSION or info.get('storage_identifier') != 'mcap':
        raise BagError(f'{meta_path}: a rosbag2 version {version} bag with '
                       f'{info.get("storage_identifier")!r} storage (ROS '
                       f'{info.get("ros_distro", "unknown")}); this tool reads version '
                       f'{BAG_VERSION} (ROS 2 Jazzy) MCAP bags')
    for name in files:
        if not (path / name).is_file():
            raise BagError(f'{path / name}: listed in metadata.yaml but missing; try: '
                           f'uav_bag recover {path}')
    return info


def scan_mcap(path):
    """
    Read an MCAP file record by record, as far as it is intact.

    :return: ``(schemas {id: Schema}, channels {id: Channel}, messages [Message], error)``
        where ``error`` says where and why reading stopped early (None if it did not).
    """
    schemas, channels, messages = {}, {}, []
    error = None
    with open(path, 'rb') as stream:
        reader = StreamReader(stream, emit_chunks=False)
        try:
            for record in reader.records:
                kind = type(record).__name__
                if kind == 'Schema':
                    schemas[record.id] = record
                elif kind == 'Channel':
                    channels[record.id] = record
                elif kind == 'Message':
                    messages.append(record)
        except (McapError, EOFError, ValueError, OSError, struct.error) as failure:
            error = f'{type(failure).__name__}: {failure}'  # keep what was read before
    return schemas, channels, messages, error


def bag_files(path):
    """Return the MCAP files of a bag folder: closed splits, then an unclosed one."""
    path = Path(path)
    closed = sorted(path.glob('*.mcap'), key=lambda p: _split_index(p.stem))
    open_splits = sorted(path.glob(f'{SPLIT_PREFIX}*/*.mcap'))
    return closed + open_splits


def _split_index(stem):
    tail = stem.rpartition('_')[2]
    return int(tail) if tail.isdigit() else -1


def recover(path):
    """
    Rebuild a readable bag and its metadata.yaml from the MCAP files on disk.

    Every file is read as far as it is intact (a split still open at a crash ends in a
    partial chunk, or has no footer) and rewritten from the messages it holds, so the
    result has the same layout as a clean recording.

    :return: ``{'files': [{'file', 'messages', 'problem'}], 'messages': total salvaged}``.
    :raises BagError: if the folder holds no MCAP file.
    """
    path = Path(path)
    files = bag_files(path)
    if not files:
        raise BagError(f'{path}: no MCAP files to recover')
    report, splits = [], []
    for source in files:
        index = len(splits)
        schemas, channels, messages, problem = scan_mcap(source)
        info = _rewrite(path, index, schemas, channels, messages)  # atomic replace
        target = path / f'{path.name}_{index}.mcap'
        if source.parent != path:
            shutil.rmtree(source.parent, ignore_errors=True)  # a split left open
        elif source != target:
            source.unlink()
        if info['message_count']:
            splits.append({'path': target.name, 'info': info})
        else:
            target.unlink()  # nothing in it (a split opened just before the crash)
        report.append({'file': str(source), 'messages': info['message_count'],
                       'problem': problem})
    write_metadata(path, splits)
    return {'files': report, 'messages': sum(r['messages'] for r in report)}


def _rewrite(path, index, schemas, channels, messages):
    """Write salvaged messages as split ``index``; return its split metadata."""
    from rosbags.rosbag2.metadata import parse_qos
    staging = path / f'.recover_{index}'
    shutil.rmtree(staging, ignore_errors=True)
    writer = Writer(staging, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    store = typestore()
    connections = {}
    for channel_id, channel in channels.items():
        schema = schemas.get(channel.schema_id)
        if schema is None:
            continue
        qos_text = channel.metadata.get('offered_qos_profiles', '')
        try:
            rihs01 = store.hash_rihs01(schema.name)
        except KeyError:
            raise BagError(f'{path}: type {schema.name} is unknown to this build; cannot '
                           'recover its topic') from None
        connections[channel_id] = writer.add_connection(
            channel.topic, schema.name, msgdef=schema.data.decode(), rihs01=rihs01,
            offered_qos_profiles=(parse_qos(yaml.safe_load(qos_text)) if qos_text else ()))
    for message in messages:
        if message.channel_id in connections:
            writer.write(connections[message.channel_id], message.log_time, message.data)
    writer.close()
    info = yaml.safe_load((staging / 'metadata.yaml').read_text())
    source, = staging.glob('*.mcap')
    source.replace(path / f'{path.name}_{index}.mcap')
    shutil.rmtree(staging)
    return info['rosbag2_bagfile_information']
