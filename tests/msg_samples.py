"""
Fill any ROS 2 message with random values, and turn any message into plain Python.

Works from the introspection data rosidl generates into every message class
(``SLOT_TYPES`` and ``get_fields_and_field_types``), so it covers every field of every
type, nested messages and sequences included, without a per-type table to keep in sync.
"""

import importlib
import string
import struct

from rosidl_parser import definition

_INT_RANGES = {
    'int8': (-2**7, 2**7), 'uint8': (0, 2**8), 'int16': (-2**15, 2**15),
    'uint16': (0, 2**16), 'int32': (-2**31, 2**31), 'uint32': (0, 2**32),
    'int64': (-2**63, 2**63), 'uint64': (0, 2**64),
}


def message_class(namespaced_type):
    """Return the Python class of a ``rosidl_parser.definition.NamespacedType``."""
    module = importlib.import_module('.'.join(namespaced_type.namespaces))
    return getattr(module, namespaced_type.name)


def _sample_value(slot_type, rng):
    if isinstance(slot_type, definition.NamespacedType):
        return sample_message(message_class(slot_type), rng)
    if isinstance(slot_type, (definition.UnboundedString, definition.BoundedString)):
        size = rng.randrange(1, 12)
        if isinstance(slot_type, definition.BoundedString):
            size = min(size, slot_type.maximum_size)
        return ''.join(rng.choices(string.ascii_letters + '_/', k=size))
    if isinstance(slot_type, definition.AbstractNestedType):
        if isinstance(slot_type, definition.Array):
            size = slot_type.size
        else:
            size = rng.randrange(2, 8)
            if isinstance(slot_type, definition.BoundedSequence):
                size = min(size, slot_type.maximum_size)
        return [_sample_value(slot_type.value_type, rng) for _ in range(size)]
    name = slot_type.typename
    if name in _INT_RANGES:
        return rng.randrange(*_INT_RANGES[name])
    if name == 'float':
        # A value float32 holds exactly, so the round trip can be compared with ==.
        return struct.unpack('<f', struct.pack('<f', rng.gauss(0.0, 100.0)))[0]
    if name in ('double', 'long double'):
        return rng.gauss(0.0, 1e6)
    if name == 'boolean':
        return rng.random() < 0.5
    if name == 'octet':
        return bytes([rng.randrange(256)])
    if name == 'char':
        return rng.randrange(128)
    raise TypeError(f'msg_samples: no sampler for field type {name!r}')


def sample_message(msg_class, rng):
    """
    Return an instance of ``msg_class`` with every field set to a random value.

    :param msg_class: a generated ROS 2 message class.
    :param rng: a ``random.Random``.
    :return: the filled message.
    """
    msg = msg_class()
    for field, slot_type in zip(msg_class.get_fields_and_field_types(), msg_class.SLOT_TYPES):
        setattr(msg, field, _sample_value(slot_type, rng))
    return msg


def to_plain(value):
    """Return a message (or field value) as nested dicts, lists and Python scalars."""
    if hasattr(type(value), 'get_fields_and_field_types'):
        return {field: to_plain(getattr(value, field))
                for field in type(value).get_fields_and_field_types()}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        items = value.tolist() if hasattr(value, 'tolist') else value
        return [to_plain(v) for v in items]
    return value


def weights_of(architecture, obs_dim=71):
    """Return a PolicyWeights of ``architecture`` over ``obs_dim`` inputs (one layer's tensors)."""
    import numpy as np
    from uav_agent.policy_weights import weights_message
    rng = np.random.default_rng(obs_dim)
    tensors = {'net.0.weight': rng.standard_normal((21, obs_dim)).astype(np.float32),
               'net.0.bias': rng.standard_normal(21).astype(np.float32)}
    return weights_message(0, 1, architecture, obs_dim, 21, tensors)
