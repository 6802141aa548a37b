"""Every uav_msgs type crosses a real process boundary over Fast DDS with all fields intact."""

import importlib
from pathlib import Path
import random
import time

from ament_index_python.packages import get_package_share_directory
from ament_index_python.resources import get_resource
from msg_samples import sample_message, to_plain
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy

REPO_ROOT = Path(__file__).resolve().parent.parent
MSG_SOURCE_DIR = REPO_ROOT / 'ros_ws' / 'src' / 'uav_msgs' / 'msg'


def installed_message_types():
    """Return the message names the built uav_msgs registers in the ament index."""
    content, _ = get_resource('rosidl_interfaces', 'uav_msgs')
    return sorted(Path(line).stem for line in content.splitlines()
                  if line.startswith('msg/') and line.endswith('.msg'))


def test_every_source_message_is_built_and_installed():
    """A .msg file left out of CMakeLists.txt would silently never be generated."""
    source = sorted(p.stem for p in MSG_SOURCE_DIR.glob('*.msg'))
    assert source == installed_message_types()
    share = Path(get_package_share_directory('uav_msgs'))
    assert all((share / 'msg' / f'{name}.msg').is_file() for name in source)


@pytest.mark.parametrize('name', installed_message_types())
def test_sample_sets_every_field(name):
    """The random sample differs from the default in every field, so the round trip checks."""
    msg_class = getattr(importlib.import_module('uav_msgs.msg'), name)
    sample = to_plain(sample_message(msg_class, random.Random(name)))
    default = to_plain(msg_class())
    for field in default:
        assert sample[field] != default[field], f'{name}.{field} kept its default value'


def test_round_trip_through_a_second_process(processes, ros_domain, ros_node):
    """Publish a random instance of each type; the echo process sends back equal ones."""
    names = installed_message_types()
    processes.python('tests/ros_echo.py', *[f'uav_msgs/{n}' for n in names],
                     domain_id=ros_domain, name='ros_echo')
    node = ros_node('roundtrip_test')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    rng = random.Random(2026)
    sent, received, publishers = {}, {}, {}
    for name in names:
        msg_class = getattr(importlib.import_module('uav_msgs.msg'), name)
        sent[name] = sample_message(msg_class, rng)
        publishers[name] = node.create_publisher(msg_class, f'roundtrip/in/{name}', qos)
        node.create_subscription(msg_class, f'roundtrip/out/{name}',
                                 lambda msg, name=name: received.setdefault(name, msg), qos)

    deadline = time.monotonic() + 30.0
    next_publish = 0.0
    while len(received) < len(names) and time.monotonic() < deadline:
        if time.monotonic() >= next_publish:
            for name in set(names) - set(received):
                publishers[name].publish(sent[name])
            next_publish = time.monotonic() + 0.25
        ros_node.executor.spin_once(timeout_sec=0.05)

    assert sorted(received) == names, f'no echo for {sorted(set(names) - set(received))}'
    for name in names:
        assert to_plain(received[name]) == to_plain(sent[name]), f'{name} changed in transit'


@pytest.mark.parametrize('obs_dim', [71, 500])  # under and over Fast DDS's fragment size
def test_tagged_weights_verify_in_another_process(processes, ros_domain, ros_node, obs_dim):
    """
    A tagged PolicyWeights comes back from a raw echo in another process with its tag valid.

    The bytes cross two process boundaries as they are (the echo republishes what it
    received); each crossing may pad the payload to 4 bytes, which the tag must cover.
    """
    from msg_samples import weights_of
    from rclpy.serialization import serialize_message
    from uav_common.auth import MissionKey
    from uav_msgs.msg import PolicyWeights

    key = MissionKey(bytes(range(32)), 'roundtrip')
    signed = key.sign_serialized(serialize_message(weights_of('mlp:64-64', obs_dim)),
                                 PolicyWeights)
    processes.python('tests/ros_echo.py', 'uav_msgs/PolicyWeights', '--raw',
                     domain_id=ros_domain, name='ros_echo_raw')
    node = ros_node('tagged_roundtrip_test')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    publisher = node.create_publisher(PolicyWeights, 'roundtrip/in/PolicyWeights', qos)
    received = []
    node.create_subscription(PolicyWeights, 'roundtrip/out/PolicyWeights', received.append,
                             qos, raw=True)
    deadline, next_publish = time.monotonic() + 30.0, 0.0
    while not received and time.monotonic() < deadline:
        if time.monotonic() >= next_publish:
            publisher.publish(signed)
            next_publish = time.monotonic() + 0.25
        ros_node.executor.spin_once(timeout_sec=0.05)
    assert received, 'no echo of the tagged weights'
    assert bytes(received[0]) == signed, 'the bytes changed in transit'
    assert key.open(received[0], PolicyWeights).obs_dim == obs_dim
