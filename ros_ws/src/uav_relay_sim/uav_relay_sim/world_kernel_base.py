"""
What every part of the compiled world step shares: the packed constants, scratch, formulas.

The constants a world works out once (``world_constants.WorldConstants`` and its
``ObservationLayout``) reach the compiled code as the vectors ``F`` (floats) and ``K``
(integers), indexed by the ``F_*`` and ``K_*`` names here (``world_kernel.pack_constants``
fills them), and three small tables. Each scalar formula of the model (a link's gain, one
hop's rate, one jammer's signal, one move's bound and clearance test, the argmax rule of the
association, the counter-based random draw) is one helper here, inlined into both the
per-world and the block code, so that the two compute it alike.
"""

import hashlib
import math
import os
from pathlib import Path

import numba
import numpy as np
from uav_common.world_layout import (EXTENDED_USER_FEATURES, OWN_FEATURES, PAIR_FEATURES,
                                     UAV_FEATURES, USER_FEATURES)

jit = numba.njit(cache=True, nogil=True)
"""A compiled function, cached beside its source."""
inline = numba.njit(cache=True, nogil=True, inline='always')
"""A compiled helper inlined where it is called: a call does not pay for the reference
counts of every array it is passed."""

BLOCK = 64
"""Worlds per block: the block's scratch (~270 kB at the default sizes) stays in L2 (1 MB);
64 ran 1.07-1.09x 32 and as fast as 128 (B = 256, 1024)."""

# F: the float constants.
(F_AREA, F_USER_TX, F_BANDWIDTH, F_NOISE, F_EXPONENT, F_MIN_D2, F_COLLISION, F_RISK,
 F_SPACING, F_SPEED, F_FAIR, F_MAX_EXTRA, F_CLEARANCE) = range(13)
F_SIZE = 13
# K: the integer (and boolean) constants; the offsets of o_i's and s's blocks (``K_*_AT``)
# come from the world's ObservationLayout.
(K_UAVS, K_PAIRS, K_LEVELS, K_OBS_USERS, K_OBS_UAVS, K_ORDER_BY_INDEX, K_EXTENDED,
 K_CAPACITY, K_MAX_PAIRS, K_MARGINAL, K_CONVOY, K_MASK, K_LOW_USERS, K_LOW_UAVS,
 K_EPISODE_LENGTH, K_OBS_DIM, K_STATE_DIM, K_OBS_PAIRS, K_LOW_PAIRS, K_EXTENDED_AT,
 K_UAV_AT, K_ENERGY_AT, K_TAU_AT, K_USERS_AT, K_USER_AT, K_PAIR_AT,
 K_PAIRS_BY_INDEX) = range(27)
K_SIZE = 27
# The widths of o_i's blocks and the places of the features in them (world_layout); o_i
# opens with the OWN own features in every mode (a constant: its loop unrolls).
OWN = len(OWN_FEATURES)
USER_WIDTH, PAIR_WIDTH, UAV_WIDTH = len(USER_FEATURES), len(PAIR_FEATURES), len(UAV_FEATURES)
EXTENDED_WIDTH = len(EXTENDED_USER_FEATURES)
U_GAIN = USER_FEATURES.index('gain_db')
E_ROLE, E_PARTNER = (EXTENDED_USER_FEATURES.index('role'),
                     EXTENDED_USER_FEATURES.index('partner_dx'))
P_MID, P_HORIZONTAL = PAIR_FEATURES.index('mid_dx'), PAIR_FEATURES.index('mid_horizontal_m')
P_SRC, P_DST = PAIR_FEATURES.index('src_dx'), PAIR_FEATURES.index('dst_dx')
P_SRC_GAIN, P_DST_GAIN = PAIR_FEATURES.index('src_gain_db'), PAIR_FEATURES.index('dst_gain_db')
# MOVES (7, 5): per move, its dx, dy, dz, extra energy and energy cost (hover + extra).
# RULE (6, 7): per move but Stay, safety.MoveRule's bound axis, bound sign, bound step,
# bound limit, move axis, offset factor (-2 v) and v^2.
# JAMMERS (J, 4): x, y, z and power of each jammer.

WAYPOINT_STREAM = np.uint64(1 << 32)
"""counter_rng's stream of the waypoint draws (the numpy backend's too)."""
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


# ------------------------------------------------------------------ scalar formulas
@inline
def gain(d2, min_d2, exponent):
    """max(d^2, d_min^2)^(-alpha / 2), as numpy computes it (x ** -1 is 1 / x there)."""
    x = max(d2, min_d2)
    if exponent == -1.0:
        return 1.0 / x
    if exponent == 1.0:
        return x
    if exponent == 2.0:
        return x * x
    return x ** exponent


@inline
def jammed(jammer, x, y, z, min_d2, exponent):
    """
    One jammer's power received at ``(x, y, z)`` and its squared distance from there.

    :param jammer: its row of JAMMERS, ``(x, y, z, power)``, read by the caller (once, out
        of a loop that stores: the compiler reloads an array after any store).
    """
    ox, oy, oz = x - jammer[0], y - jammer[1], z - jammer[2]
    squared = ox * ox + oy * oy + oz * oz
    return gain(squared, min_d2, exponent) * jammer[3], squared


@inline
def within_bounds(bound, position):
    """
    Whether a move keeps a UAV inside the area and band.

    :param bound: the move's ``(sign, step, limit)`` (RULE's columns 1 to 3, read by the
        caller as ``jammed``'s jammer); ``position`` the UAV's on the bound's axis.
    """
    return position * bound[0] + bound[1] <= bound[2]


@inline
def moved_squared(factor, v2, offset, squared):
    """
    Return the squared distance to another UAV after a move: ``d^2 - 2 v o + v^2``.

    :param factor: the move's ``-2 v`` and ``v2`` its ``v^2`` (RULE's columns 5 and 6, read
        by the caller); ``offset`` o to the other UAV along the move's axis, ``squared`` d^2.
    """
    return offset * factor + (squared + v2)


@inline
def better_relay(i, score, best, value):
    """
    Apply the association's argmax rule: return ``(best, value)`` after UAV i's score.

    UAV i takes the pair from ``best`` (of ``value``) if it is the first UAV or scores
    strictly more (numpy's argmax on ties).
    """
    if i == 0 or score > value:
        return i, score
    return best, value


@inline
def hop_rate(share, signal, interference, noise):
    """Shannon rate of one hop: ``share log2(1 + S / (noise + max(I, 0)))``, in bit/s."""
    return share * math.log2(1.0 + signal / (noise + max(interference, 0.0)))


@inline
def pair_rates(bandwidth, noise, load, up_signal, up_interference, down_signal,
               down_interference):
    """Uplink, downlink and two-hop rate of a pair relayed by a UAV of ``load`` pairs."""
    share = bandwidth / max(load, 1)
    up = hop_rate(share, up_signal, up_interference, noise)
    down = hop_rate(share, down_signal, down_interference, noise)
    return up, down, min(up, down)


@jit
def splitmix64(x):
    """counter_rng.splitmix64 of one uint64."""
    z = x + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@jit
def uniform_at(key, counter, slot):
    """counter_rng.uniform_at of one key, counter and slot: a float in [0, 1)."""
    stream = splitmix64(key ^ splitmix64(counter))
    bits = splitmix64(stream + slot)
    return np.float64(bits >> np.uint64(11)) * (1.0 / 2.0 ** 53)


# -------------------------------------------------------------------------- sorting
@jit
def sort_small(keys, count):
    """Sort ``keys[:count]`` in place: insertion sort (numba's sort costs ~2 us a call)."""
    for j in range(1, count):
        key = keys[j]
        at = j - 1
        while at >= 0 and keys[at] > key:
            keys[at + 1] = keys[at]
            at -= 1
        keys[at + 1] = key


@jit
def nearest(row, keys, count, low):
    """world_numpy.nearest_indices of ``row[:count]``: pack bits with index, sort, unpack."""
    bits = row.view(np.int64)
    for j in range(count):
        keys[j] = (bits[j] & ~low) | j
    sort_small(keys, count)
    for j in range(count):
        keys[j] &= low


# -------------------------------------------------------------------------- scratch
@jit
def world_scratch(K):
    """
    Allocate the scratch of one world for the per-world observation and radio.

    :return: ``(offsets (N, 2C + N, 3, 1), d2 (N, 2C + N, 1), gains (N, 2C, 1), jam
        (C + N,), row (2C + N,), keys (2C + N,))``: the geometry has the block scratch's
        layout with one world column, so that the same writers read both.
    """
    n, nodes = K[K_UAVS], 2 * K[K_PAIRS] + K[K_UAVS]
    return (np.empty((n, nodes, 3, 1)), np.empty((n, nodes, 1)),
            np.empty((n, 2 * K[K_PAIRS], 1)), np.empty(K[K_PAIRS] + n), np.empty(nodes),
            np.empty(nodes, dtype=np.int64))


@jit
def block_scratch(K, w):
    """
    Allocate the scratch of one block of ``w`` worlds, world index innermost.

    :return: ``(geometry, sort, flags, radio)``: geometry ``(offsets (N, 2C + N, 3, w),
        d2 (N, 2C + N, w), gain (N, 2C, w): the user links, jam (C + N, w): at the
        destinations, then the UAVs, nearest (w,), d2's bits as int64)``; sort ``(keys
        (2C + N, w), rank (2C + N, w), rank_uavs (N, w), mid (C, w): the pairs' midpoint
        distances, mid's bits, order (2C + N + 1,))``; flags ``(alive, allowed, closest)``
        ``(w,)``; radio, see ``world_kernel_radio.radio_block``.
    """
    n, c = K[K_UAVS], K[K_PAIRS]
    nodes = 2 * c + n
    d2, mid = np.empty((n, nodes, w)), np.empty((c, w))
    geometry = (np.empty((n, nodes, 3, w)), d2, np.empty((n, 2 * c, w)),
                np.empty((c + n, w)), np.empty(w), d2.view(np.int64))
    sort = (np.empty((nodes, w), dtype=np.int64), np.empty((nodes, w), dtype=np.int64),
            np.empty((n, w), dtype=np.int64), mid, mid.view(np.int64),
            np.empty(nodes + 1, dtype=np.int64))
    flags = (np.empty(w, dtype=np.bool_), np.empty(w, dtype=np.bool_), np.empty(w))
    radio = (np.empty((n, w), dtype=np.bool_), np.empty((n, w), dtype=np.int64),
             np.empty((c, w), dtype=np.int64), np.empty((n, c, w)), np.empty((n, c, w)),
             np.empty((n, c, w)), np.empty((n, w)), np.empty((c, w)), np.empty((n, w)),
             np.empty(w, dtype=np.bool_), np.empty(w), np.empty(w), np.empty((3, c, w)))
    return geometry, sort, flags, radio


# ----------------------------------------------------------------- the compiled cache
KERNEL_MODULES = ('world_kernel_base', 'world_kernel_geometry', 'world_kernel_observe',
                  'world_kernel_radio', 'world_kernel')
"""The modules of the compiled step, which inline each other's helpers."""


def forget_stale_cache(cache_dir=None):
    """
    Drop numba's cached kernels when any module of the compiled step has changed.

    numba checks a cached function against the file it is defined in only, not against the
    files of the helpers it inlines; so the cache is keyed here by the digest of all the
    kernel's modules (a ``world_kernel.sources`` file beside it), and emptied of their
    compiled code when the digest differs. :return: whether stale code was dropped.
    """
    here = Path(__file__).resolve().parent
    folder = Path(cache_dir) if cache_dir else here / '__pycache__'
    digest = hashlib.sha256()
    try:
        for name in KERNEL_MODULES:
            digest.update((here / f'{name}.py').read_bytes())
    except OSError:  # loaded from elsewhere (a benchmark's copy of another revision)
        return False
    stamp = folder / 'world_kernel.sources'
    try:
        if stamp.read_text() == digest.hexdigest():
            return False
    except OSError:
        pass
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for path in folder.iterdir():
            if path.name.split('.')[0] in KERNEL_MODULES and path.suffix in ('.nbi', '.nbc'):
                path.unlink(missing_ok=True)
        temporary = folder / f'world_kernel.sources.{os.getpid()}'
        temporary.write_text(digest.hexdigest())
        temporary.replace(stamp)
    except OSError:  # a read-only install: numba falls back to its user-wide cache
        return False
    return True


forget_stale_cache(getattr(getattr(sort_small, '_cache', None), '_cache_path', None))
