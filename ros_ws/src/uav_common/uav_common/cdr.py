"""
CDR (XCDR1, little endian) payloads by hand: the pieces our writers share, and one reader.

rclpy builds a message object field by field in Python and converts it again at publish
and at receipt. For the messages of every tick that is a large part of a node's Python
time, so the simulator writes observations and markers as CDR bytes here (which
``Publisher.publish`` takes as they are), and ``decode`` reads any message made of
primitives, strings and nested messages straight from the received bytes. Every writer has
a test that rclpy decodes its bytes to the intended message at the length rclpy's own
serialization has (rclpy leaves its padding bytes uninitialised, so the bytes themselves
are not compared), and ``decode`` a test against rclpy's reading. Alignment counts from
the start of the payload, after the 4-byte encapsulation header.
"""

import functools
import importlib
import re
import struct
import types

import numpy as np

ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little endian, no options
_STAMP = struct.Struct('<iI')


def string(text):
    """Return a CDR string: its length (with the NUL), its bytes and the NUL; no padding."""
    data = text.encode() + b'\x00'
    return struct.pack('<I', len(data)) + data


def pad(buffer, alignment):
    """Pad the bytearray ``buffer`` (which starts with the header) to ``alignment``."""
    buffer += bytes(-(len(buffer) - 4) % alignment)


def stamp(sim_time_s):
    """Return a builtin_interfaces/Time of ``sim_time_s`` seconds (sec, nanosec) as CDR."""
    seconds = int(sim_time_s)
    return _STAMP.pack(seconds, int(round((sim_time_s - seconds) * 1e9)))


def sequence(buffer, array, count=None):
    """
    Append a sequence: its length ``count`` (default ``array.size``), then ``array``'s bytes.

    ``array`` is contiguous and little endian; its elements are aligned to their item size
    (at most 8), the length to 4. ``count`` is the number of sequence elements when one
    element is several numbers (a geometry_msgs/Point is 3 float64).
    """
    pad(buffer, 4)
    buffer += struct.pack('<I', array.size if count is None else count)
    if array.size:
        pad(buffer, min(array.itemsize, 8))
        buffer += array.tobytes()


# ------------------------------------------------------------------------------ decoding
_PRIMITIVES = {'boolean': '?', 'octet': 'B', 'char': 'B', 'uint8': 'B', 'int8': 'b',
               'uint16': 'H', 'int16': 'h', 'uint32': 'I', 'int32': 'i', 'uint64': 'Q',
               'int64': 'q', 'float': 'f', 'double': 'd'}
_SEQUENCE = re.compile(r'^sequence<([\w/]+)(?:, ?\d+)?>$')
_ARRAY = re.compile(r'^([\w/]+)\[(\d+)\]$')
_LENGTH = struct.Struct('<I')


class CdrError(ValueError):
    """Bytes that are not a whole CDR message of the expected type (truncated, too long)."""


def _message_class(type_name):
    """Return the generated class of ``package/Name`` (or ``package/msg/Name``)."""
    package, name = type_name.split('/')[0], type_name.split('/')[-1]
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _plan(msg_type):
    """
    Return ``[(field, kind, detail)]`` of a message class for ``decode``, or raise TypeError.

    kind is 'scalar' (detail: a Struct), 'string', 'array' or 'sequence' (detail: numpy
    little-endian dtype, and the count for an array) or 'struct' (detail: its class).
    Sequences and arrays of messages and wide strings are not supported.
    """
    plan = []
    for field, kind in msg_type.get_fields_and_field_types().items():
        array, sequence = _ARRAY.match(kind), _SEQUENCE.match(kind)
        element = (array or sequence).group(1) if (array or sequence) else kind
        if element not in _PRIMITIVES and element != 'string' and '/' not in element:
            raise TypeError(f'{msg_type.__name__}.{field}: type {kind} is not supported')
        if array or sequence:
            if element not in _PRIMITIVES:
                raise TypeError(f'{msg_type.__name__}.{field}: {kind} is not supported')
            dtype = np.dtype('<' + _PRIMITIVES[element])
            plan.append((field, 'array', (dtype, int(array.group(2)))) if array
                        else (field, 'sequence', dtype))
        elif kind == 'string':
            plan.append((field, 'string', None))
        elif kind in _PRIMITIVES:
            plan.append((field, 'scalar', struct.Struct('<' + _PRIMITIVES[kind])))
        else:
            nested = _message_class(kind)
            _plans(nested)  # refuses what the nested message cannot hold
            plan.append((field, 'struct', nested))
    return plan


@functools.lru_cache(maxsize=None)
def _plans(msg_type):
    return _plan(msg_type)


@functools.lru_cache(maxsize=None)
def _decoded_class(msg_type):
    """Return a SimpleNamespace subclass named like the message (errors name the message)."""
    return type(msg_type.__name__, (types.SimpleNamespace,), {'__slots__': ()})


def supports(msg_type):
    """Return True if ``decode`` can read this message class (no sequences of messages)."""
    try:
        _plans(msg_type)
    except TypeError:
        return False
    return True


def decode(data, msg_type):
    """
    Return the message in CDR ``data`` as an object with the message's fields.

    Scalars are Python numbers, strings ``str``, nested messages such objects again, and
    arrays and sequences read-only numpy views of ``data`` (no copy), little endian. It reads
    what rclpy's ``deserialize_message`` reads (a test checks both on every message type it
    supports) without building the generated message in Python.

    :raises CdrError: if ``data`` is not a little-endian CDR payload of exactly this type
        (truncated, a length beyond its end, bytes left over beyond padding).
    :raises TypeError: for a message type ``supports`` refuses.
    """
    _plans(msg_type)  # TypeError for what is not supported, whatever the bytes
    data = bytes(data) if not isinstance(data, bytes) else data
    if len(data) < 4 or data[1] != 1:
        raise CdrError(f'{msg_type.__name__}: not a little-endian CDR payload')
    try:
        message, offset = _decode(data, 4, msg_type, msg_type.__name__)
    except struct.error:
        raise CdrError(f'{msg_type.__name__}: {len(data)} bytes, truncated') from None
    if len(data) - offset > 8:  # Fast DDS pads the payload's end to 4 (at most 8 here)
        raise CdrError(f'{msg_type.__name__}: {len(data) - offset} bytes left over after '
                       f'the message')
    return message


def _decode(data, offset, msg_type, path):
    values = {}
    for field, kind, detail in _plans(msg_type):
        if kind == 'scalar':
            offset += -(offset - 4) % detail.size
            values[field] = detail.unpack_from(data, offset)[0]
            offset += detail.size
        elif kind == 'struct':
            values[field], offset = _decode(data, offset, detail, f'{path}.{field}')
            continue
        else:
            if kind == 'array':
                dtype, count = detail
            else:
                offset += -(offset - 4) % 4
                (count,), offset = _LENGTH.unpack_from(data, offset), offset + 4
                dtype = np.dtype('B') if kind == 'string' else detail
            if count:
                offset += -(offset - 4) % min(dtype.itemsize, 8)
            end = offset + count * dtype.itemsize
            if end > len(data):
                raise CdrError(f'{path}.{field}: {count} elements go past the '
                               f'end of {len(data)} bytes')
            if kind == 'string':
                if count == 0 or data[end - 1] != 0:
                    raise CdrError(f'{path}.{field}: a string without its NUL')
                values[field] = data[offset:end - 1].decode('utf-8', 'replace')
            else:
                values[field] = np.frombuffer(data, dtype, count, offset)
            offset = end
    return _decoded_class(msg_type)(**values), offset
