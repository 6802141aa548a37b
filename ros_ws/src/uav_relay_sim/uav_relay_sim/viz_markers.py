"""
One world of a tick as a ``visualization_msgs/MarkerArray`` for Foxglove and RViz.

The simulator publishes it on ``/viz/markers`` (world ``viz_world``, 0 by default) only
while someone subscribes; ``--record`` records it, so a bag opens in Foxglove or RViz and
shows the mission. Frame ``map``, metres, stamped with the simulated time. One marker per
kind of thing (a ``*_LIST`` of points, coloured per point), so a tick costs a few markers
whatever N_U and N_C are:

=================  =============  ===========================================================
namespace          type           what
=================  =============  ===========================================================
``uavs``           SPHERE_LIST    the UAVs, coloured by power level (``POWER_COLORS``: green
                                  lowest, yellow, red highest; grey before a first action)
``uav_labels``     TEXT           ``uav_i`` above each UAV (one marker each, id = i)
``sources``        CUBE_LIST      the sources S_n (blue)
``destinations``   SPHERE_LIST    the destinations D_n (orange)
``pairs``          LINE_LIST      S_n to D_n of every pair (thin grey)
``relay_links``    LINE_LIST      S_n -> UAV -> D_n of every served pair, coloured by the
                                  pair's rate (``rate_color``: blue 0 to yellow at
                                  ``RATE_FULL_MBPS`` and above)
``jammers``        SPHERE         one per jammer (id = j): a translucent red sphere of radius
                                  ``dominance_radius_m``
``jammer_centres`` CUBE_LIST      the jammers' antennas (dark red)
=================  =============  ===========================================================

A jammer's sphere is where its interference dominates: a receiver inside it hears the jammer
louder than a UAV at the highest power level straight above it at mid altitude,
``r = h_mid * (P_J / P_max) ** (1 / alpha)``.
"""

import struct

import numpy as np
from uav_common import cdr

MSG_TYPE = 'visualization_msgs/msg/MarkerArray'
FRAME_ID = 'map'
RATE_FULL_MBPS = 1.0
"""A relay link's colour saturates at this pair rate, in Mbit/s."""
POWER_COLORS = ((0.2, 0.8, 0.2), (1.0, 0.85, 0.1), (0.9, 0.15, 0.1))
"""UAV colour per power level, lowest first (more levels: interpolated)."""
NAMESPACES = ('uavs', 'uav_labels', 'sources', 'destinations', 'pairs', 'relay_links',
              'jammers', 'jammer_centres')


def dominance_radius_m(config):
    """Return the radius of a jammer's sphere, in m (see the module docstring)."""
    h_mid = 0.5 * (config.altitude_min_m + config.altitude_max_m)
    ratio = config.jammer_power_w / max(config.power_levels_w)
    return h_mid * ratio ** (1.0 / config.path_loss_exponent)


def power_color(level, num_levels):
    """Return the (r, g, b) of a UAV at power ``level`` of ``num_levels``."""
    if num_levels <= 1:
        return POWER_COLORS[-1]
    t = level / (num_levels - 1) * (len(POWER_COLORS) - 1)
    low = min(int(t), len(POWER_COLORS) - 2)
    f = t - low
    return tuple((1 - f) * a + f * b for a, b in zip(POWER_COLORS[low], POWER_COLORS[low + 1]))


def rate_color(rate_mbps):
    """Return the (r, g, b) of a relay link: blue at 0, green, yellow at RATE_FULL_MBPS."""
    t = min(max(rate_mbps / RATE_FULL_MBPS, 0.0), 1.0)
    if t < 0.5:
        return (0.1, 0.3 + 1.2 * t, 0.9 - 1.2 * t)
    return (0.1 + 1.8 * (t - 0.5), 0.9, 0.3 - 0.4 * (t - 0.5))


ADD, CUBE_LIST, LINE_LIST, SPHERE, SPHERE_LIST, TEXT = 0, 6, 5, 2, 7, 9  # Marker.* constants
_FRAME = cdr.string(FRAME_ID)
# What follows a marker's colours, all empty, from a 4-aligned offset: texture_resource,
# texture (sensor_msgs/CompressedImage: stamp 0, frame_id, format, data) and uv_coordinates.
_EMPTY = cdr.string('') + bytes(3)
_TEXTURE = _EMPTY + bytes(8) + _EMPTY + _EMPTY + bytes(4) + bytes(4)
# After the text: mesh_resource, mesh_file (filename, data), mesh_use_embedded_materials.
_MESH = _EMPTY + _EMPTY + bytes(4) + b'\x00'
_FIXED = struct.Struct('<10d4fiI?')  # pose, scale, colour, lifetime, frame_locked: no gaps


def _marker(buffer, stamp, ns, kind, scale, rgb=(1.0, 1.0, 1.0), alpha=1.0, marker_id=0,
            position=(0.0, 0.0, 0.0), points=None, colors=None, text=''):
    """
    Append one visualization_msgs/Marker (action ADD, identity orientation) as CDR.

    rclpy's message objects and their conversion at publish cost about 2.5 ms for one
    tick's markers on a 2-core machine, rosbags' serializer about 1.5 ms: both build and
    walk an object per point. This writes the fixed parts in one ``struct`` call and the
    point and colour arrays as numpy bytes; a test checks the result byte for byte against
    rclpy's ``serialize_message``.
    """
    cdr.pad(buffer, 4)
    buffer += stamp
    buffer += _FRAME
    buffer += cdr.string(ns)
    cdr.pad(buffer, 4)
    buffer += struct.pack('<iii', marker_id, kind, ADD)
    cdr.pad(buffer, 8)
    x, y, z = position
    buffer += _FIXED.pack(x, y, z, 0.0, 0.0, 0.0, 1.0, *scale, *rgb, alpha, 0, 0, False)
    for array, width, dtype in ((points, 3, '<f8'), (colors, 4, '<f4')):  # Point[], ColorRGBA[]
        array = np.ascontiguousarray(() if array is None else array, dtype).reshape(-1, width)
        cdr.sequence(buffer, array, count=len(array))
    cdr.pad(buffer, 4)
    buffer += _TEXTURE
    buffer += cdr.string(text)
    cdr.pad(buffer, 4)
    buffer += _MESH


def markers_message(snapshot, world, config, sim_time_s, info=None):
    """
    Return the MarkerArray of world ``world`` at one tick, serialized (CDR bytes).

    Written as CDR directly (``_marker``); ``Publisher.publish`` takes the bytes as they are.

    :param snapshot: ``RelayWorld.snapshot()`` (batch-first arrays).
    :param world: which of the B worlds to draw.
    :param config: the WorldConfig.
    :param sim_time_s: the simulated time of the tick (the markers' stamp).
    :param info: the ``info`` of the step that led here (links, rates), or None (tick 0,
        or a world just reset: no links yet).
    """
    stamp = cdr.stamp(sim_time_s)
    uavs = snapshot['uav_positions'][world]
    sources = snapshot['source_positions'][world]
    destinations = snapshot['destination_positions'][world]
    levels = np.asarray(config.power_levels_w)
    power = snapshot['uav_tx_power'][world]
    palette = np.array([(0.6, 0.6, 0.6, 1.0)]
                       + [(*power_color(k, len(levels)), 1.0) for k in range(len(levels))])
    level = np.where(power > 0, np.abs(levels[None] - power[:, None]).argmin(axis=1) + 1, 0)
    jammers = snapshot['jammer_positions']
    ends, colors = np.zeros((0, 3)), np.zeros((0, 4))
    if info is not None:
        assignment = info['assignment'][world]
        served = np.flatnonzero(assignment >= 0)
        relays = uavs[assignment[served]]
        ends = np.stack((sources[served], relays, relays, destinations[served]), 1)
        rates = info['pair_rate_bps'][world][served] / 1e6
        colors = np.repeat([(*rate_color(r), 1.0) for r in rates], 4, axis=0)
    radius = dominance_radius_m(config)
    buffer = bytearray(cdr.ENCAPSULATION)
    buffer += struct.pack('<I', len(uavs) + len(jammers) + 6)  # the markers below
    _marker(buffer, stamp, 'uavs', SPHERE_LIST, (4.0, 4.0, 4.0), points=uavs,
            colors=palette[level])
    for i, (x, y, z) in enumerate(uavs):
        _marker(buffer, stamp, 'uav_labels', TEXT, (0.0, 0.0, 4.0), marker_id=i,
                position=(x, y, z + 4.0), text=f'uav_{i}')
    _marker(buffer, stamp, 'sources', CUBE_LIST, (3.0, 3.0, 3.0), (0.15, 0.4, 0.95),
            points=sources)
    _marker(buffer, stamp, 'destinations', SPHERE_LIST, (3.0, 3.0, 3.0), (1.0, 0.55, 0.1),
            points=destinations)
    _marker(buffer, stamp, 'pairs', LINE_LIST, (0.3, 0.0, 0.0), (0.6, 0.6, 0.6), 0.6,
            points=np.stack((sources, destinations), 1))
    _marker(buffer, stamp, 'relay_links', LINE_LIST, (0.6, 0.0, 0.0), points=ends,
            colors=colors)
    for j, position in enumerate(jammers):
        _marker(buffer, stamp, 'jammers', SPHERE, (2 * radius,) * 3, (0.9, 0.1, 0.1), 0.15,
                marker_id=j, position=position)
    _marker(buffer, stamp, 'jammer_centres', CUBE_LIST, (3.0, 3.0, 3.0), (0.5, 0.0, 0.0),
            points=jammers)
    return bytes(buffer)
