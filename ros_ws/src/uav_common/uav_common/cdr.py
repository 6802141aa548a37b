"""
The pieces of a CDR (XCDR1, little endian) payload that our hand-written serializers share.

rclpy builds a message object field by field in Python and converts it again at publish;
for the messages a node sends every tick (observations, markers) that costs more than the
rest of the tick. Those are written as CDR bytes here, which ``Publisher.publish`` takes as
they are; each writer has a test that its bytes are rclpy's ``serialize_message`` of the
same message, byte for byte. Alignment counts from the start of the payload, after the
4-byte encapsulation header.
"""

import struct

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
