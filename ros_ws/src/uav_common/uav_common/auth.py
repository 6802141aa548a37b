"""
The mission's authenticated graph: HMAC-SHA256 tags on every message a node acts on.

The Fast DDS wheel has no DDS Security plugins (and there is no sros2 wheel), so a process
on the same ROS domain could otherwise publish messages of its own on any topic. Every
``PolicyWeights``, ``Action``, ``Transition``, ``Observation``, ``WorldState`` and
``Metrics`` therefore starts with ``uint8[32] auth_tag`` (``graph.Topic.untagged`` says why
the two stock types are not tagged): HMAC-SHA256 (Python's ``hmac``) under the mission
key, a file of 32 random bytes that never goes on the wire, into a bag, a log or a
checkpoint, over

    b'uav-relay-marl/auth/1' 0 mission_id 0 type_name 0 CDR[:4] CDR[36:]

where CDR is the message serialized (rclpy/Fast-CDR) and padded with zeros to a multiple of
4 bytes, as Fast DDS carries it to another process: its 4-byte encapsulation header, the
tag (bytes 4..36, a fixed-size field first in the message, so nothing after it moves with
its value) and everything else. The tag thus covers every field, including the message's
own sequence number (``Action.tick``, ``Transition.tick``) or order (``PolicyWeights``'
epoch and version), and the mission id ties it to one mission: a message recorded in
another mission with the same key does not verify. What a receiver does with the order is
its own rule (the simulator takes one action per agent for the current tick that names
the observation it sent, the trainer one transition per new tick, an agent only newer
weights and observations of a newer tick); a message that fails is dropped,
counted per topic (``DropCounter``) and never changes state.

``MissionKey.sign`` / ``open`` work on rclpy messages and serialized bytes (rclpy is
imported when they are called); the tag itself is pure ``hmac``. Without a key (``None``),
``sign_message`` publishes the message as it is and ``open_message`` only deserializes:
the mode of nodes started by hand without ``swarm.key_file``, which they log as a warning.
"""

import functools
import hashlib
import hmac
import os
from pathlib import Path
import secrets

from uav_common import cdr

KEY_BYTES = 32
TAG_BYTES = 32
_TAG = slice(4, 4 + TAG_BYTES)  # after the CDR encapsulation header
_DOMAIN = b'uav-relay-marl/auth/1\0'
_SHA256_BLOCK = 64  # bytes: HMAC pads the key to the hash's block
_CDR_ALIGNMENT = 4  # bytes: Fast DDS pads a serialized payload to this on the wire


class AuthError(ValueError):
    """A message failed authentication; the text says why (never the key)."""


def create_key_file(path):
    """
    Write a new mission key (32 random bytes) to ``path``, readable by its owner only.

    :raises FileExistsError: if ``path`` exists (a key is never overwritten).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, 'wb') as f:
        f.write(secrets.token_bytes(KEY_BYTES))
    return path


def read_key_file(path):
    """
    Return the 32 key bytes of ``path``.

    :raises ValueError: naming the file if it is missing, not 32 bytes, or readable or
        writable by anyone but its owner (the key is as secret as the mission).
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode
        secret = path.read_bytes()
    except OSError as error:
        raise ValueError(f'mission key {path}: {error.strerror}') from None
    if mode & 0o077:
        raise ValueError(f'mission key {path}: mode {mode & 0o777:o} lets others read it; '
                         f'chmod 600 {path}')
    if len(secret) != KEY_BYTES:
        raise ValueError(f'mission key {path}: {len(secret)} bytes, expected {KEY_BYTES}')
    return secret


class MissionKey:
    """The mission key and id: tags messages and checks tags. Its repr hides the key."""

    def __init__(self, secret, mission_id):
        """
        Hold the key of one mission.

        :param secret: the 32 key bytes.
        :param mission_id: the mission's id (text, the same on every host of the mission).
        """
        if len(secret) != KEY_BYTES:
            raise ValueError(f'a mission key has {KEY_BYTES} bytes, got {len(secret)}')
        if not mission_id:
            raise ValueError('a mission key needs a mission id')
        self._secret = bytes(secret)
        self.mission_id = str(mission_id)
        self._prefix = _DOMAIN + self.mission_id.encode() + b'\0'
        # type name -> the inner and outer sha256 states of HMAC, after the padded key (and,
        # inner, what precedes the message's bytes)
        self._bases = {}

    @classmethod
    def from_file(cls, path, mission_id):
        """Return the key of ``path`` (see ``read_key_file``) for ``mission_id``."""
        return cls(read_key_file(path), mission_id)

    def __repr__(self):
        """Show the mission id, never the key."""
        return f'MissionKey(mission_id={self.mission_id!r})'

    def tag(self, type_name, serialized):
        """Return the 32-byte tag of a serialized message (its tag bytes are skipped)."""
        states = self._bases.get(type_name) or self._hash_states(type_name)
        # HMAC-SHA256 written out (RFC 2104) from two sha256 states that have taken the
        # padded key and the prefix: a message costs two copies, three updates and two
        # digests, about half of hmac.HMAC.copy's path and fewer cold cache lines
        # (uav_bench swarm --only auth prints both). The body is sliced, a copy: on
        # the small messages of every tick cheaper than a memoryview, and a push's copy of
        # its weights is microseconds of a push's milliseconds.
        inner = states[0].copy()
        inner.update(serialized[:_TAG.start])
        inner.update(serialized[_TAG.stop:])
        outer = states[1].copy()
        outer.update(inner.digest())
        return outer.digest()

    def _hash_states(self, type_name):
        """Return (and keep) the inner and outer sha256 states of ``type_name``'s tags."""
        padded = self._secret.ljust(_SHA256_BLOCK, b'\0')  # a key shorter than the block
        inner = hashlib.sha256(bytes(b ^ 0x36 for b in padded))
        inner.update(self._prefix + type_name.encode() + b'\0')
        outer = hashlib.sha256(bytes(b ^ 0x5C for b in padded))
        self._bases[type_name] = inner, outer
        return inner, outer

    def sign(self, message):
        """Return ``message`` serialized with its tag set (bytes for ``publish``)."""
        from rclpy.serialization import serialize_message
        return self.sign_serialized(serialize_message(message), type(message))

    def sign_serialized(self, serialized, msg_type):
        """
        Return the serialized ``msg_type`` message ``serialized`` with its tag set.

        The bytes come back padded with zeros to a multiple of 4, and the tag covers the
        padding: that is the payload a reader in another process receives, because Fast DDS
        pads a serialized payload to 4 bytes on the wire (a ``PolicyWeights`` of
        ``'mlp:64-64'`` is 41,541 bytes sent and 41,544 received). Tagged unpadded, such a
        message verified in its own process and failed in every other one.
        """
        padding = -len(serialized) % _CDR_ALIGNMENT
        tag = self.tag(type_name(msg_type), serialized if not padding
                       else bytes(serialized) + bytes(padding))
        return b''.join((serialized[:_TAG.start], tag, serialized[_TAG.stop:],
                         bytes(padding)))

    def check(self, serialized, msg_type):
        """Raise AuthError unless the serialized message's tag is this mission's."""
        if len(serialized) < _TAG.stop:
            raise AuthError(f'{len(serialized)} bytes: too short for a tagged message')
        expected = self.tag(type_name(msg_type), serialized)
        if not hmac.compare_digest(expected, serialized[_TAG]):
            raise AuthError('bad authentication tag (another key, another mission or '
                            'altered bytes)')

    def open(self, serialized, msg_type):  # noqa: A003 (a method, not the builtin)
        """Return the message of ``serialized`` after checking its tag (AuthError if bad)."""
        self.check(serialized, msg_type)
        return deserialize(serialized, msg_type)


@functools.lru_cache(maxsize=None)
def type_name(msg_type):
    """Return ``package/msg/Name`` of a generated message class."""
    module = msg_type.__module__.split('.')
    return f'{module[0]}/msg/{msg_type.__name__}'


def deserialize(serialized, msg_type):
    """
    Deserialize CDR bytes; AuthError (naming the type) if they are not that message.

    A message ``cdr.decode`` reads (no sequence of messages: Action, Observation,
    Transition) comes back as its reading, numpy views of the bytes in the fields, at half
    rclpy's cost or less; others (PolicyWeights) as rclpy's message.
    """
    if cdr.supports(msg_type):
        try:
            return cdr.decode(serialized, msg_type)
        except cdr.CdrError as error:
            raise AuthError(f'not a {type_name(msg_type)}: {error}') from None
    from rclpy.serialization import deserialize_message
    try:
        return deserialize_message(bytes(serialized), msg_type)
    except Exception as error:  # noqa: B902  (rclpy raises a bare RuntimeError-like type)
        raise AuthError(f'not a {type_name(msg_type)}: {error}') from None


def sign_message(key, message):
    """Return what to publish: the signed bytes, or the message itself without a key."""
    return message if key is None else key.sign(message)


def sign_serialized(key, serialized, msg_type):
    """Return what to publish of serialized bytes: tagged, or as they are without a key."""
    return serialized if key is None else key.sign_serialized(serialized, msg_type)


def open_message(key, serialized, msg_type):
    """Return the message of received bytes, checked when there is a key (AuthError)."""
    return deserialize(serialized, msg_type) if key is None else key.open(serialized,
                                                                          msg_type)


def mission_key(key_file, mission_id):
    """Return the MissionKey of a ``swarm.key_file`` / ``swarm.mission_id`` pair, or None."""
    if not key_file:
        return None
    return MissionKey.from_file(key_file, mission_id)


def carries_tag(serialized):
    """Return True if serialized tagged-type bytes hold a non-zero tag (a keyed sender)."""
    return len(serialized) >= _TAG.stop and any(serialized[_TAG])


class DropCounter:
    """
    Messages dropped per topic and reason; the first few of each topic are logged.

    It also says, in one line per topic, when a node cannot be talking to its mission: none
    of the first ``alarm_after`` messages of a topic passed its tag (this node or the sender
    holds another key or mission id, or none), or, on a node without a key, the messages it
    reads carry a tag (the mission is authenticated, so what this node sends is dropped).
    """

    def __init__(self, log, first=5, alarm=None, alarm_after=20):
        """
        Count from zero.

        :param log: callable taking one line (e.g. a node logger's ``warning``).
        :param first: how many drops of each topic to log (then every 1000th).
        :param alarm: callable taking the one-line alarms (default ``log``).
        :param alarm_after: failed tags in a row, none passed yet, before the alarm.
        """
        self.log, self.first = log, first
        self.alarm, self.alarm_after = alarm or log, alarm_after
        self.counts = {}
        self.last = {}  # topic -> (reason, detail) of its latest drop
        self.verified = set()  # topics on which a message passed its tag
        self.alarmed = set()  # topics whose one-line alarm was given

    def drop(self, topic, reason, detail=''):
        """Count one dropped message of ``topic`` for ``reason`` ('auth', 'replay', ...)."""
        per_topic = self.counts.setdefault(topic, {})
        count = per_topic[reason] = per_topic.get(reason, 0) + 1
        self.last[topic] = reason, detail
        total = sum(per_topic.values())
        if total <= self.first or total % 1000 == 0:
            self.log(f'dropped a message on {topic} ({reason}, {total} dropped there so far)'
                     + (f': {detail}' if detail else ''))
        if (reason == 'auth' and count >= self.alarm_after and topic not in self.verified
                and topic not in self.alarmed):
            self.alarmed.add(topic)
            self.alarm(f'no message on {topic} has passed its tag ({count} failed): its sender '
                       f'and this node hold different mission keys or ids (swarm.key_file, '
                       f'swarm.mission_id), or one of them has none, or only a stranger '
                       f'sends on it')

    def receive(self, key, topic, serialized, msg_type, note=''):
        """
        Return the message of bytes received on ``topic``, or None where it fails its tag.

        A failed tag is counted as an 'auth' drop (``note`` appended to its detail); a
        message that passed is noted (without a key: said once if it carried a tag).
        """
        try:
            message = open_message(key, serialized, msg_type)
        except AuthError as error:
            self.drop(topic, 'auth', f'{error}{note}')
            return None
        if key is None:
            self.unkeyed(topic, serialized)
        else:
            self.passed(topic)
        return message

    def passed(self, topic):
        """Note that a message of ``topic`` passed its tag."""
        self.verified.add(topic)

    def unkeyed(self, topic, serialized):
        """On a node without a key: say once per topic if what it reads there is tagged."""
        if topic not in self.alarmed and carries_tag(serialized):
            self.alarmed.add(topic)
            self.alarm(f'the messages on {topic} carry a mission tag but this node has no '
                       f'swarm.key_file: the mission is authenticated, so what this node '
                       f'sends is dropped by its readers')

    def total(self):
        """Return the number of messages dropped on every topic."""
        return sum(sum(reasons.values()) for reasons in self.counts.values())

    def describe(self, topic):
        """Return e.g. ``'3 dropped (auth: bad authentication tag ...)'`` for ``topic``."""
        count = sum(self.counts.get(topic, {}).values())
        if not count:
            return 'none dropped'
        reason, detail = self.last[topic]
        return f'{count} dropped ({reason}' + (f': {detail})' if detail else ')')
