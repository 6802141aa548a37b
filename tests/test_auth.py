"""The mission key and the HMAC tags of weights, actions and transitions (uav_common.auth)."""

import hmac
import os

from msg_samples import weights_of
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from uav_common.auth import (AuthError, create_key_file, DropCounter, mission_key, MissionKey,
                             open_message, read_key_file, sign_message, type_name)
from uav_common.swarm_messages import action_message
from uav_msgs.msg import Action, PolicyWeights, Transition

SECRET = bytes(range(32))


def an_action(tick=7, actions=(1, 2, 3)):
    """Return an Action of agent 2."""
    return action_message(tick, 2, np.array(actions), 4, 0.1, 'ctde', 7.0)


def test_signed_messages_open_with_the_same_key_and_mission():
    """Sign, then open: the same message back; the tag is in the message's first field."""
    key = MissionKey(SECRET, 'm1')
    signed = key.sign(an_action())
    opened = key.open(signed, Action)
    assert opened.tick == 7 and list(opened.actions) == [1, 2, 3]
    assert bytes(opened.auth_tag) == key.tag('uav_msgs/msg/Action', signed)
    assert any(opened.auth_tag)


@pytest.mark.parametrize('size', [36, 104, 50_000])
def test_the_tag_is_the_documented_hmac(size):
    """
    HMAC-SHA256 over domain, mission id, type name and the bytes around the tag.

    The module docstring's formula, written out with one-shot hmac.digest: tags made before
    the key's HMAC state was kept between messages (bags recorded then) still verify.
    """
    key, data = MissionKey(SECRET, 'sortie-3'), os.urandom(size)
    expected = hmac.digest(SECRET, b'uav-relay-marl/auth/1\0sortie-3\0uav_msgs/msg/Action\0'
                           + data[:4] + data[36:], 'sha256')
    assert key.tag('uav_msgs/msg/Action', data) == expected
    assert key.tag('uav_msgs/msg/Action', bytearray(data)) == expected  # any bytes-like
    assert key.tag('uav_msgs/msg/Transition', data) != expected


@pytest.mark.parametrize('other', [
    MissionKey(bytes(31) + b'\1', 'm1'),  # another key
    MissionKey(SECRET, 'm2'),  # the same key in another mission (a replay across missions)
])
def test_another_key_or_mission_fails(other):
    """A tag made under another key, or the same key for another mission, does not verify."""
    with pytest.raises(AuthError, match='bad authentication tag'):
        MissionKey(SECRET, 'm1').open(other.sign(an_action()), Action)


def test_every_byte_is_covered():
    """Flipping any single byte of a signed message (tag or payload) makes it fail."""
    key = MissionKey(SECRET, 'm1')
    signed = bytearray(key.sign(an_action()))
    for index in range(len(signed)):
        changed = bytearray(signed)
        changed[index] ^= 0x01
        with pytest.raises(AuthError):
            key.check(bytes(changed), Action)
    key.check(bytes(signed), Action)


def test_the_type_is_covered_and_garbage_is_named():
    """A tag is for one type; short or random bytes are an AuthError, never a crash."""
    key = MissionKey(SECRET, 'm1')
    with pytest.raises(AuthError, match='bad authentication tag'):
        key.check(key.sign(an_action()), Transition)
    with pytest.raises(AuthError, match='too short'):
        key.check(b'\0\1\0\0', Action)
    rng = np.random.default_rng(0)
    for size in (40, 100, 5000):
        with pytest.raises(AuthError):
            key.open(rng.bytes(size), PolicyWeights)
    with pytest.raises(AuthError, match='not a uav_msgs/msg/Action'):
        open_message(None, b'\0\1\0\0' + bytes(5), Action)


def test_no_key_passes_messages_through():
    """Without a key a node publishes the message itself and only deserializes."""
    message = an_action()
    assert sign_message(None, message) is message
    assert open_message(None, serialize_message(message), Action).tick == 7
    assert mission_key('', '') is None


def test_key_files(tmp_path):
    """A new key is 32 bytes, mode 0600, never overwritten; bad files are named."""
    path = create_key_file(tmp_path / 'k' / 'mission.key')
    assert os.stat(path).st_mode & 0o777 == 0o600
    secret = read_key_file(path)
    assert len(secret) == 32 and secret != bytes(32)
    with pytest.raises(FileExistsError):
        create_key_file(path)
    assert read_key_file(path) == secret
    key = mission_key(str(path), 'abc')
    assert 'abc' in repr(key) and secret.hex() not in repr(key) and str(secret) not in repr(key)
    os.chmod(path, 0o644)
    with pytest.raises(ValueError, match='lets others read it'):
        read_key_file(path)
    short = tmp_path / 'short.key'
    short.write_bytes(b'x' * 16)
    os.chmod(short, 0o600)
    with pytest.raises(ValueError, match='16 bytes, expected 32'):
        read_key_file(short)
    with pytest.raises(ValueError, match='missing.key'):
        read_key_file(tmp_path / 'missing.key')
    with pytest.raises(ValueError, match='mission id'):
        MissionKey(secret, '')


def test_type_names():
    """The type inside the tag is package/msg/Name."""
    assert type_name(PolicyWeights) == 'uav_msgs/msg/PolicyWeights'


def test_drop_counter_counts_per_topic_and_logs_the_first():
    """Drops are counted per topic and reason; only the first few of a topic are logged."""
    lines = []
    drops = DropCounter(lines.append, first=2)
    for _ in range(5):
        drops.drop('/uav_1/action', 'auth', 'bad tag')
    drops.drop('/transition', 'replay')
    assert drops.counts == {'/uav_1/action': {'auth': 5}, '/transition': {'replay': 1}}
    assert drops.total() == 6
    assert len(lines) == 3 and '/uav_1/action' in lines[0] and 'bad tag' in lines[0]


@pytest.mark.parametrize('size', [100, 101, 102, 103])
def test_signed_bytes_are_padded_to_four_and_the_tag_covers_the_padding(size):
    """
    A signed message is padded with zeros to a multiple of 4, as Fast DDS carries it.

    Every ``PolicyWeights`` serializes to 1 byte past a multiple of 4 (it ends with its
    65-byte digest string), and a payload under Fast DDS's fragment size arrives in another
    process padded: tagged before padding, the released configuration's weights
    ('mlp:64-64', 41,541 bytes sent, 41,544 received) verified where they were made and in
    no agent.
    """
    key, data = MissionKey(SECRET, 'm1'), os.urandom(size)
    signed = key.sign_serialized(data, Action)
    assert len(signed) == size + (-size % 4)
    assert signed[:4] == data[:4] and signed[36:size] == data[36:] and not any(signed[size:])
    expected = hmac.digest(SECRET, b'uav-relay-marl/auth/1\0m1\0uav_msgs/msg/Action\0'
                           + signed[:4] + signed[36:], 'sha256')
    assert signed[4:36] == expected
    key.check(signed, Action)
    assert key.sign_serialized(signed, Action) == signed  # padded once only


@pytest.mark.parametrize('obs_dim', [71, 500])  # one payload, and one in fragments
def test_signed_weights_open_past_their_padding(obs_dim):
    """A padded PolicyWeights deserializes (rclpy) as the message it was."""
    key = MissionKey(SECRET, 'm1')
    plain = serialize_message(weights_of('mlp:64-64', obs_dim))
    assert len(plain) % 4 == 1
    opened = key.open(key.sign_serialized(plain, PolicyWeights), PolicyWeights)
    assert opened.architecture == 'mlp:64-64' and opened.obs_dim == obs_dim
    assert opened.digest == weights_of('mlp:64-64', obs_dim).digest


def test_a_topic_on_which_nothing_verifies_is_named_in_one_line():
    """Twenty failed tags and none passed: one alarm naming the topic; none once one passed."""
    lines, alarms = [], []
    drops = DropCounter(lines.append, alarm=alarms.append)
    for _ in range(19):
        drops.drop('/uav_1/observation', 'auth', 'bad authentication tag')
    assert not alarms
    for _ in range(30):
        drops.drop('/uav_1/observation', 'auth', 'bad authentication tag')
    assert len(alarms) == 1 and '/uav_1/observation' in alarms[0], alarms
    assert 'swarm.key_file' in alarms[0] and '\n' not in alarms[0]
    drops.passed('/uav_2/observation')
    for _ in range(50):
        drops.drop('/uav_2/observation', 'auth', 'bad authentication tag')
    assert len(alarms) == 1  # a stranger beside a working sender: counted, no alarm


def test_an_unkeyed_node_says_once_that_what_it_reads_is_tagged():
    """Without a key: tagged bytes on a topic are named once; untagged ones never."""
    from uav_common.swarm_messages import observation_bytes
    from uav_msgs.msg import Observation
    alarms = []
    drops = DropCounter(lambda line: None, alarm=alarms.append)
    plain = observation_bytes(0, 0, np.zeros((1, 3), np.float32), np.ones((1, 2), bool),
                              np.ones(1, bool), 0.0)
    drops.unkeyed('/uav_0/observation', plain)
    assert not alarms
    signed = MissionKey(SECRET, 'm1').sign_serialized(plain, Observation)
    for _ in range(3):
        drops.unkeyed('/uav_0/observation', signed)
    assert len(alarms) == 1 and 'no swarm.key_file' in alarms[0], alarms
