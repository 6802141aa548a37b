"""The hand-written CDR decoder reads what rclpy reads, and refuses what is not a message."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from uav_common import cdr
from uav_msgs.msg import Action, Metrics, Observation, PolicyWeights, Transition

SUPPORTED = (Observation, Action, Transition, Clock)


def random_message(msg_type, rng):
    """Return a message of ``msg_type`` with every field random (sequences of random length)."""
    message = msg_type()
    for field, kind in msg_type.get_fields_and_field_types().items():
        if kind.startswith('sequence<'):
            element = kind[len('sequence<'):-1]
            size = int(rng.integers(0, 40))
            if element == 'float':
                setattr(message, field, rng.normal(size=size).astype(np.float32).tolist())
            elif element == 'uint64':
                setattr(message, field, rng.integers(0, 2**63, size, dtype=np.uint64).tolist())
            else:
                setattr(message, field, rng.integers(0, 256, size).tolist())
        elif kind.endswith(']'):
            setattr(message, field, rng.integers(0, 256, int(kind[6:-1])).tolist())
        elif kind == 'string':
            setattr(message, field, 'ctde-ü' * int(rng.integers(0, 3)))
        elif kind in ('uint64', 'uint32'):
            setattr(message, field, int(rng.integers(0, 2**31)))
        elif kind == 'int32':
            setattr(message, field, int(rng.integers(-2**31, 2**31)))
        elif kind == 'float':
            setattr(message, field, float(np.float32(rng.normal())))
        else:  # a nested message
            setattr(message, field, random_message(type(getattr(message, field)), rng))
    return message


def same(decoded, message):
    """Assert that a decoded object holds exactly the fields of an rclpy message."""
    for field in type(message).get_fields_and_field_types():
        ours, theirs = getattr(decoded, field), getattr(message, field)
        if hasattr(theirs, 'get_fields_and_field_types'):
            same(ours, theirs)
        elif isinstance(ours, np.ndarray):
            assert np.array_equal(ours, np.asarray(theirs, dtype=ours.dtype)), field
            assert ours.dtype.itemsize == np.asarray(theirs).dtype.itemsize or len(ours) == 0
        else:
            assert ours == theirs, field


@pytest.mark.parametrize('msg_type', SUPPORTED, ids=lambda t: t.__name__)
def test_decode_reads_what_rclpy_reads(msg_type):
    """Random messages of every supported type: rclpy's serialization, decoded the same."""
    rng = np.random.default_rng(3)
    for _ in range(30):
        data = serialize_message(random_message(msg_type, rng))
        same(cdr.decode(data, msg_type), deserialize_message(data, msg_type))
    decoded = cdr.decode(data, msg_type)
    assert type(decoded).__name__ == msg_type.__name__  # errors name the message


def test_sequences_of_messages_are_not_supported():
    """Messages holding Tensor[] or Metric[] go through rclpy; decode says why it refuses."""
    assert cdr.supports(Observation) and not cdr.supports(PolicyWeights)
    assert not cdr.supports(Metrics)
    with pytest.raises(TypeError, match='tensors'):
        cdr.decode(bytes(100), PolicyWeights)


def test_truncated_or_padded_or_foreign_bytes_are_named():
    """Every prefix of a message, bytes left over, big endian: CdrError, nothing else."""
    rng = np.random.default_rng(4)
    data = serialize_message(random_message(Observation, rng))
    for end in range(len(data) - 3):  # Fast DDS pads the end to 4: the last bytes may go
        with pytest.raises(cdr.CdrError, match='Observation'):
            cdr.decode(data[:end], Observation)
    with pytest.raises(cdr.CdrError, match='left over'):
        cdr.decode(data + bytes(16), Observation)
    with pytest.raises(cdr.CdrError, match='little-endian'):
        cdr.decode(b'\x00\x00' + data[2:], Observation)
    for _ in range(300):  # random bytes: decoded or refused, never another exception
        garbage = cdr.ENCAPSULATION + rng.integers(0, 256, int(rng.integers(0, 200)),
                                                   dtype=np.uint8).tobytes()
        try:
            cdr.decode(garbage, Observation)
        except cdr.CdrError:
            pass
