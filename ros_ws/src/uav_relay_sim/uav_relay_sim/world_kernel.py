"""
The world step compiled with numba: world.py's numpy arithmetic, written as loops.

``RelayWorld(..., kernel='numba')`` (or ``UAV_WORLD_KERNEL=numba``) runs each step as one
call of ``step`` (and each reset or placement as one call of ``observe``); the numpy path in
``world.py`` stays the reference and the default, and ``tests/test_world_kernel.py`` checks
that the two agree. They agree exactly on everything decided by comparisons (the safety
mask, the applied actions, positions, energies, waypoints, the association, which users each
UAV observes and in which order) because those are the same IEEE operations in the same
order, and on the float32 observations; rates and rewards agree to 1e-12 relative, not
always to the last bit, because numpy may take log2/log10/tanh from its own SIMD library and
adds some short axes pairwise, where these loops call the C library and add in index order.

Every function takes the world's batch-last arrays (``(3, N, B)`` positions and so on, see
``RelayWorld``) and works through the worlds in blocks of ``BLOCK``: within a block the
world index is the innermost loop over scratch laid out world-last, so the compiler runs
the geometry, the safety mask and the association as SIMD loops over worlds (what the
numpy path gets from its batch-last layout). The nearest users are ranked by comparisons
across worlds instead of sorted world by world (``_rank``); writing o_i and the log2/log10
calls go world by world. Each world's arithmetic is the same in any block, so
world b's result never depends on the others or on the block size. The worlds after the
last full block (all of them when B < BLOCK) go through compact per-world code (the
``_world`` functions), because a block's loops run at a width of one cost more than a
whole step of one world; a test checks that both give world b the same bits. Arguments are
plain arrays (numba unboxes a tuple or a NamedTuple of many fields far more slowly than a
few arrays): the constants a world works out once (``world_constants.WorldConstants``,
with its ``ObservationLayout``) are packed by ``pack_constants`` into the vectors ``F``
(floats) and ``K`` (integers), indexed by the names below, and three small tables. This
module reads those two objects only, never ``world.py``. Compiled code is cached
beside this file (numba ``cache=True``; ``scripts/setup.sh`` compiles it once), so a process
only loads it.
"""

import math

import numba
import numpy as np
from uav_common.world_layout import (EXTENDED_USER_FEATURES, OWN_FEATURES, PAIR_FEATURES,
                                     UAV_FEATURES, USER_FEATURES)
from uav_relay_sim.world_constants import packing

_jit = numba.njit(cache=True, nogil=True)
_inline = numba.njit(cache=True, nogil=True, inline='always')  # hot helpers that take arrays:
# inlined, a call does not pay for the reference counts of every array it is passed

BLOCK = 64
"""Worlds per block: the block's scratch (~270 kB at the default sizes) stays in L2 (1 MB on
issue 10's machine); 64 ran 1.07-1.09x 32 and as fast as 128 there (B = 256, 1024)."""

# F: the float constants.
(F_AREA, F_USER_TX, F_BANDWIDTH, F_NOISE, F_EXPONENT, F_MIN_D2, F_COLLISION, F_RISK,
 F_SPACING, F_SPEED, F_FAIR, F_MAX_EXTRA, F_CLEARANCE) = range(13)
# K: the integer (and boolean) constants.
(K_UAVS, K_PAIRS, K_LEVELS, K_OBS_USERS, K_OBS_UAVS, K_ORDER_BY_INDEX, K_EXTENDED,
 K_CAPACITY, K_MAX_PAIRS, K_MARGINAL, K_CONVOY, K_MASK, K_LOW_USERS, K_LOW_UAVS,
 K_EPISODE_LENGTH, K_OBS_DIM, K_STATE_DIM, K_OBS_PAIRS, K_LOW_PAIRS, K_EXTENDED_AT,
 K_UAV_AT, K_ENERGY_AT, K_TAU_AT, K_USERS_AT) = range(24)
# The widths of o_i's blocks and the places of the features in them (world_layout): the
# users' (or the pairs') block starts right after the own features, at OWN.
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

_WAYPOINT_STREAM = np.uint64(1 << 32)  # counter_rng stream of the waypoint draws (world.py)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


def pack_constants(constants):
    """Return ``(F, K, MOVES, RULE, JAMMERS)`` of a ``world_constants.WorldConstants``."""
    c, layout = constants.config, constants.layout
    table, clearance_squared = constants.move_rule.table()
    f = np.zeros(13)
    f[[F_AREA, F_USER_TX, F_BANDWIDTH, F_NOISE, F_EXPONENT, F_MIN_D2, F_COLLISION, F_RISK,
       F_SPACING, F_SPEED, F_FAIR, F_MAX_EXTRA, F_CLEARANCE]] = [
        c.area_size_m, c.user_tx_power_w, c.bandwidth_hz, c.noise_power_w,
        -0.5 * c.path_loss_exponent, c.min_link_distance_m * c.min_link_distance_m,
        c.collision_distance_m, c.risk_distance_m, c.ideal_spacing_m,
        c.user_speed_m_per_step, constants.fair_share, constants.max_extra,
        clearance_squared]
    i = np.zeros(24, dtype=np.int64)
    i[[K_UAVS, K_PAIRS, K_LEVELS, K_OBS_USERS, K_OBS_UAVS, K_ORDER_BY_INDEX, K_EXTENDED,
       K_CAPACITY, K_MAX_PAIRS, K_MARGINAL, K_CONVOY, K_MASK, K_LOW_USERS, K_LOW_UAVS,
       K_EPISODE_LENGTH, K_OBS_DIM, K_STATE_DIM, K_OBS_PAIRS, K_LOW_PAIRS, K_EXTENDED_AT,
       K_UAV_AT, K_ENERGY_AT, K_TAU_AT, K_USERS_AT]] = [
        c.num_uavs, c.num_pairs, len(constants.power_levels), c.obs_num_users,
        layout.uavs, c.obs_order == 'index', c.obs_mode == 'extended',
        c.max_pairs_per_uav < c.num_pairs, c.max_pairs_per_uav, c.credit == 'marginal',
        constants.convoy, bool(c.safety_mask), packing(2 * c.num_pairs)[0],
        packing(c.num_uavs)[0], c.episode_length, layout.obs_dim, layout.state_dim,
        c.obs_mode == 'pairs', packing(c.num_pairs)[0], layout.extended_at, layout.uav_at,
        layout.energy_at, layout.tau_stay_at, layout.users_at]
    assert layout.own == layout.user_at == layout.pair_at == OWN  # the kernel's constants
    moves = np.column_stack((constants.moves, constants.extra_energy, constants.move_cost))
    jammers = np.column_stack((constants.jammers, constants.jammer_power.reshape(-1)))
    return (f, i, np.ascontiguousarray(moves, dtype=np.float64), table,
            np.ascontiguousarray(jammers, dtype=np.float64).reshape(-1, 4))


# ---------------------------------------------------------------------- helpers
@_jit
def _gain(d2, min_d2, exponent):
    """max(d^2, d_min^2)^(-alpha / 2), as numpy computes it (x ** -1 is 1 / x there)."""
    x = max(d2, min_d2)
    if exponent == -1.0:
        return 1.0 / x
    if exponent == 1.0:
        return x
    if exponent == 2.0:
        return x * x
    return x ** exponent


@_jit
def _splitmix64(x):
    """counter_rng.splitmix64 of one uint64."""
    z = x + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@_jit
def _uniform_at(key, counter, slot):
    """counter_rng.uniform_at of one key, counter and slot: a float in [0, 1)."""
    stream = _splitmix64(key ^ _splitmix64(counter))
    bits = _splitmix64(stream + slot)
    return np.float64(bits >> np.uint64(11)) * (1.0 / 2.0 ** 53)


@_inline
def _hop_rate(share, signal, interference, noise):
    """Shannon rate of one hop: ``share log2(1 + S / (noise + max(I, 0)))``, in bit/s."""
    return share * math.log2(1.0 + signal / (noise + max(interference, 0.0)))


# ------------------------------------------------ one world at a time (B % BLOCK)
@_jit
def _sort_small(keys, count):
    """Sort ``keys[:count]`` in place: insertion sort (numba's sort costs ~2 us a call)."""
    for j in range(1, count):
        key = keys[j]
        at = j - 1
        while at >= 0 and keys[at] > key:
            keys[at + 1] = keys[at]
            at -= 1
        keys[at + 1] = key


@_jit
def _nearest(row, keys, count, low):
    """world.nearest_indices of ``row[:count]``: pack value bits with index, sort, unpack."""
    bits = row.view(np.int64)
    for j in range(count):
        keys[j] = (bits[j] & ~low) | j
    _sort_small(keys, count)
    for j in range(count):
        keys[j] &= low


@_jit
def _world_scratch(K):
    """Allocate the scratch of one world for ``_observe_world`` and ``_radio_world``."""
    n, nodes = K[K_UAVS], 2 * K[K_PAIRS] + K[K_UAVS]
    return (np.empty((n, nodes, 3)), np.empty((n, nodes)), np.empty((n, 2 * K[K_PAIRS])),
            np.empty(K[K_PAIRS] + n), np.empty(nodes), np.empty(nodes, dtype=np.int64))


@_jit
def _observe_world(F, K, MOVES, RULE, JAMMERS, uav, users, b, offsets, d2, gain, jam,
                   jammer_d2, obs, state, mask, row, keys):
    """
    World b's geometry, gains, jamming, safety mask, o_i and s (world.py's ``_refresh``).

    Writes the scratch ``offsets`` (N, 2C + N, 3), ``d2`` (N, 2C + N), ``gain`` (N, 2C:
    the user links) and
    ``jam`` (C + N: at the destinations, then the UAVs), and world b's rows of
    ``jammer_d2``, ``obs``, ``state`` and ``mask``. Returns whether any UAV is alive.
    """
    _geometry_world(F, K, uav, users, b, offsets, d2, gain)
    _jamming_world(F, K, JAMMERS, uav, users, b, jam, jammer_d2)
    any_alive = _mask_world(F, K, RULE, uav, b, offsets, d2, mask)
    _own_view_world(K, uav, b, offsets, d2, gain, obs, row, keys)
    _state_world(K, uav, users, b, state)
    return any_alive


@_inline
def _geometry_world(F, K, uav, users, b, offsets, d2, gain):
    """UAV i to every node of world b: the 2C users, then the UAVs (self: infinity)."""
    n, nu = K[K_UAVS], 2 * K[K_PAIRS]
    min_d2, exponent = F[F_MIN_D2], F[F_EXPONENT]
    for i in range(n):
        for node in range(nu + n):
            if node < nu:
                x, y, z = users[0, node, b], users[1, node, b], users[2, node, b]
            else:
                x, y, z = uav[0, node - nu, b], uav[1, node - nu, b], uav[2, node - nu, b]
            ox, oy, oz = x - uav[0, i, b], y - uav[1, i, b], z - uav[2, i, b]
            offsets[i, node, 0] = ox
            offsets[i, node, 1] = oy
            offsets[i, node, 2] = oz
            squared = ox * ox + oy * oy + oz * oz
            if node == nu + i:
                squared = np.inf
            d2[i, node] = squared
            if node < nu:  # the UAV-UAV gains are never used
                gain[i, node] = _gain(squared, min_d2, exponent)


@_inline
def _jamming_world(F, K, JAMMERS, uav, users, b, jam, jammer_d2):
    """Jamming at world b's destinations and UAVs, jammer by jammer; the nearest jammer."""
    n, c = K[K_UAVS], K[K_PAIRS]
    nu = 2 * c
    min_d2, exponent = F[F_MIN_D2], F[F_EXPONENT]
    for node in range(c, nu + n):
        if node < nu:
            x, y, z = users[0, node, b], users[1, node, b], users[2, node, b]
        else:
            x, y, z = uav[0, node - nu, b], uav[1, node - nu, b], uav[2, node - nu, b]
        total, nearest = 0.0, np.inf
        for j in range(JAMMERS.shape[0]):
            ox, oy, oz = x - JAMMERS[j, 0], y - JAMMERS[j, 1], z - JAMMERS[j, 2]
            squared = ox * ox + oy * oy + oz * oz
            received = _gain(squared, min_d2, exponent) * JAMMERS[j, 3]
            total = received if j == 0 else total + received
            nearest = min(nearest, squared)
        jam[node - c] = total
        if node >= nu:
            jammer_d2[b, node - nu] = nearest


@_inline
def _mask_world(F, K, RULE, uav, b, offsets, d2, mask):
    """World b's safety mask (safety.MoveRule, each of the 6 moves); whether any UAV lives."""
    n, p, nu = K[K_UAVS], K[K_LEVELS], 2 * K[K_PAIRS]
    any_alive = False
    for i in range(n):
        alive = uav[3, i, b] > 0
        any_alive = any_alive or alive
        for a in range(p):
            mask[b, i, a] = True  # Stay, at any power
        for move in range(6):
            axis = int(RULE[move, 0])
            allowed = uav[axis, i, b] * RULE[move, 1] + RULE[move, 2] <= RULE[move, 3]
            if allowed and K[K_MASK] and n > 1:
                along, factor, squared_move = int(RULE[move, 4]), RULE[move, 5], RULE[move, 6]
                closest = np.inf
                for other in range(n):
                    moved = (offsets[i, nu + other, along] * factor
                             + (d2[i, nu + other] + squared_move))
                    closest = min(closest, moved)
                allowed = closest >= F[F_CLEARANCE]
            allowed = allowed and alive
            for a in range(p):
                mask[b, i, (move + 1) * p + a] = allowed
    return any_alive


@_inline
def _own_view_world(K, uav, b, offsets, d2, gain, obs, row, keys):
    """Write world b's o_i: own state, the K nearest users (or those K in order), ..."""
    n, c, nk = K[K_UAVS], K[K_PAIRS], K[K_OBS_USERS]
    nu = 2 * c
    for i in range(n):
        for f in range(OWN):
            obs[b, i, f] = uav[f, i, b]
        if K[K_OBS_PAIRS]:
            _observe_pairs_world(K, i, b, offsets, gain, obs, row, keys)
            _observe_uavs_world(K, i, b, offsets, d2, obs, row, keys)
            continue
        for u in range(nu):
            row[u] = d2[i, u]
        _nearest(row, keys, nu, K[K_LOW_USERS])
        order = keys[:nk]
        if K[K_ORDER_BY_INDEX]:
            _sort_small(order, nk)
        for slot in range(nk):
            user, at = order[slot], OWN + USER_WIDTH * slot
            for axis in range(3):
                obs[b, i, at + axis] = offsets[i, user, axis]
            obs[b, i, at + U_GAIN] = 10.0 * math.log10(gain[i, user])
        if K[K_EXTENDED]:
            start = K[K_EXTENDED_AT]
            for slot in range(nk):  # each user's role and its partner's offset
                user = order[slot]
                partner = user + c if user < c else user - c
                at = start + EXTENDED_WIDTH * slot
                obs[b, i, at + E_ROLE] = 1.0 if user < c else -1.0
                for axis in range(3):
                    obs[b, i, at + E_PARTNER + axis] = offsets[i, partner, axis]
            _observe_uavs_world(K, i, b, offsets, d2, obs, row, keys)


@_inline
def _state_world(K, uav, users, b, state):
    """Write world b's s: positions, then energies, then tau_stay, then the users."""
    n, nu = K[K_UAVS], 2 * K[K_PAIRS]
    energy_at, tau_at, users_at = K[K_ENERGY_AT], K[K_TAU_AT], K[K_USERS_AT]
    for i in range(n):
        for axis in range(3):
            state[b, 3 * i + axis] = uav[axis, i, b]
        state[b, energy_at + i] = uav[3, i, b]
        state[b, tau_at + i] = uav[4, i, b]
    for u in range(nu):
        for axis in range(3):
            state[b, users_at + 3 * u + axis] = users[axis, u, b]


@_jit
def _observe_pairs_world(K, i, b, offsets, gain, obs, row, keys):
    """UAV i's entries of the 'pairs' o_i, nearest midpoint first (world._pair_observation)."""
    c = K[K_PAIRS]
    for pair in range(c):
        mx = 0.5 * (offsets[i, pair, 0] + offsets[i, c + pair, 0])
        my = 0.5 * (offsets[i, pair, 1] + offsets[i, c + pair, 1])
        row[pair] = np.sqrt(mx * mx + my * my)
    _nearest(row, keys, c, K[K_LOW_PAIRS])
    for slot in range(c):
        pair = keys[slot]
        at = OWN + PAIR_WIDTH * slot
        for axis in range(3):
            source, destination = offsets[i, pair, axis], offsets[i, c + pair, axis]
            obs[b, i, at + P_MID + axis] = 0.5 * (source + destination)
            obs[b, i, at + P_SRC + axis] = source
            obs[b, i, at + P_DST + axis] = destination
        mx = 0.5 * (offsets[i, pair, 0] + offsets[i, c + pair, 0])
        my = 0.5 * (offsets[i, pair, 1] + offsets[i, c + pair, 1])
        obs[b, i, at + P_HORIZONTAL] = np.sqrt(mx * mx + my * my)
        obs[b, i, at + P_SRC_GAIN] = 10.0 * math.log10(gain[i, pair])
        obs[b, i, at + P_DST_GAIN] = 10.0 * math.log10(gain[i, c + pair])


@_jit
def _observe_uavs_world(K, i, b, offsets, d2, obs, row, keys):
    """Fill the last 3 M numbers of UAV i's o_i: the offsets of the M nearest other UAVs."""
    n, nu, m = K[K_UAVS], 2 * K[K_PAIRS], K[K_OBS_UAVS]
    if m == 0:
        return
    start = K[K_UAV_AT]
    for other in range(n):
        row[other] = d2[i, nu + other]
    _nearest(row, keys, n, K[K_LOW_UAVS])
    for slot in range(m):
        for axis in range(3):
            obs[b, i, start + UAV_WIDTH * slot + axis] = offsets[i, nu + keys[slot], axis]


@_jit
def _radio_world(F, K, gain, jam, tx_power, alive, without, b, load, assignment, ul, dl,
                 score, ul_other, dl_heard, uplink, downlink, pair_rate, uav_rate):
    """
    Association and rates of world b (world.py's ``_radio``), UAV ``without`` silent.

    :param alive: ``(N, B)`` who may relay; ``without`` a UAV to treat as not alive
        (marginal credit), or -1. Writes the per-world rows given and returns the team
        throughput in Mbit/s.
    """
    _associate_world(F, K, gain, tx_power, alive, without, b, load, assignment, ul, dl, score)
    return _rates_world(F, K, jam, load, assignment, ul, dl, ul_other, dl_heard, uplink,
                        downlink, pair_rate, uav_rate)


@_inline
def _associate_world(F, K, gain, tx_power, alive, without, b, load, assignment, ul, dl,
                     score):
    """World b's hop signals, and each pair's relay (pairs in index order); the loads."""
    n, c = K[K_UAVS], K[K_PAIRS]
    any_alive = False
    for i in range(n):
        relay = alive[i, b] and i != without
        any_alive = any_alive or relay
        load[i] = 0
        for pair in range(c):
            up = F[F_USER_TX] * gain[i, pair]
            down = tx_power[i, b] * gain[i, c + pair]
            ul[i, pair] = up
            dl[i, pair] = down
            score[i, pair] = min(up, down) if relay else -np.inf
    for pair in range(c):  # pairs in index order; first best UAV (argmax) on ties
        best = -1
        if K[K_CAPACITY]:
            value = -np.inf
            for i in range(n):
                s = score[i, pair] if load[i] < K[K_MAX_PAIRS] else -np.inf
                if i == 0 or s > value:
                    best, value = i, s
            if not np.isfinite(value):
                best = -1
        elif any_alive:
            best, value = 0, score[0, pair]
            for i in range(1, n):
                if score[i, pair] > value:
                    best, value = i, score[i, pair]
        assignment[pair] = best
        if best >= 0:
            load[best] += 1


@_inline
def _rates_world(F, K, jam, load, assignment, ul, dl, ul_other, dl_heard, uplink, downlink,
                 pair_rate, uav_rate):
    """World b's co-channel interference and every hop's rate; the team's Mbit/s."""
    n, c = K[K_UAVS], K[K_PAIRS]
    for i in range(n):  # uplink co-channel: the sources of other UAVs' pairs
        own, total = 0.0, 0.0
        for pair in range(c):
            total += ul[i, pair]
            if assignment[pair] == i:
                own += ul[i, pair]
        ul_other[i] = total - own
    for pair in range(c):  # downlink co-channel: every relaying UAV
        heard = 0.0
        for i in range(n):
            if load[i] > 0:
                heard += dl[i, pair]
        dl_heard[pair] = heard
    for i in range(n):
        uav_rate[i] = 0.0
    throughput = 0.0
    for pair in range(c):
        relay = assignment[pair]
        if relay < 0:
            uplink[pair] = 0.0
            downlink[pair] = 0.0
            pair_rate[pair] = 0.0
            continue
        share = F[F_BANDWIDTH] / max(load[relay], 1)
        interference_up = ul_other[relay] + jam[c + relay]
        interference_down = dl_heard[pair] - dl[relay, pair] + jam[pair]
        up = _hop_rate(share, ul[relay, pair], interference_up, F[F_NOISE])
        down = _hop_rate(share, dl[relay, pair], interference_down, F[F_NOISE])
        uplink[pair], downlink[pair] = up, down
        rate = min(up, down)
        pair_rate[pair] = rate
        throughput += rate
        uav_rate[relay] += rate
    return throughput / 1e6


# -------------------------------------------------------------------- scratch
@_jit
def _scratch(K, w):
    """
    Allocate the scratch of one block of ``w`` worlds, world index innermost (module text).

    :return: ``(geometry, sort, flags, radio)``: geometry ``(offsets (N, 2C + N, 3, w),
        d2 (N, 2C + N, w), gain (N, 2C, w): the user links, jam (C + N, w): at the
        destinations, then the UAVs, nearest (w,), d2's bits as int64)``; sort ``(keys
        (2C + N, w), rank (2C + N, w), rank_uavs (N, w), mid (C, w): the pairs' midpoint
        distances, mid's bits, order (2C + N + 1,))``; flags ``(alive, allowed, closest)``
        ``(w,)``; radio, see ``_radio``.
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


# -------------------------------------------------------------------- observing
@_inline
def _gain_row(d2, out, w, min_d2, exponent):
    """``out[:w] = _gain(d2[:w])``, the exponent's case chosen once for the row."""
    if exponent == -1.0:
        for bb in range(w):
            out[bb] = 1.0 / max(d2[bb], min_d2)
    elif exponent == 1.0:
        for bb in range(w):
            out[bb] = max(d2[bb], min_d2)
    elif exponent == 2.0:
        for bb in range(w):
            x = max(d2[bb], min_d2)
            out[bb] = x * x
    else:
        for bb in range(w):
            out[bb] = max(d2[bb], min_d2) ** exponent


@_inline
def _jamming(F, JAMMERS, points, index, b0, w, total, nearest):
    """Add up the jamming at node ``points[:, index]`` of worlds ``b0 .. b0 + w``."""
    min_d2, exponent = F[F_MIN_D2], F[F_EXPONENT]
    if JAMMERS.shape[0] == 0:
        for bb in range(w):
            total[bb] = 0.0
            nearest[bb] = np.inf
    for j in range(JAMMERS.shape[0]):  # jammer by jammer, as world.py adds them
        jx, jy, jz, power = JAMMERS[j, 0], JAMMERS[j, 1], JAMMERS[j, 2], JAMMERS[j, 3]
        for bb in range(w):
            b = b0 + bb
            ox, oy, oz = points[0, index, b] - jx, points[1, index, b] - jy, \
                points[2, index, b] - jz
            squared = ox * ox + oy * oy + oz * oz
            received = _gain(squared, min_d2, exponent) * power
            if j == 0:
                total[bb] = received
                nearest[bb] = min(np.inf, squared)
            else:
                total[bb] = total[bb] + received
                nearest[bb] = min(nearest[bb], squared)


@_jit
def _geometry(F, K, JAMMERS, uav, users, b0, w, geometry, jammer_d2):
    """Offsets, squared distances, user-link gains and jamming of worlds ``b0 .. b0 + w``."""
    offsets, d2, gain, jam, nearest = geometry[:5]
    n, c = K[K_UAVS], K[K_PAIRS]
    nu = 2 * c
    for i in range(n):  # UAV i to every node: the 2C users, then the UAVs (self: infinity)
        for node in range(nu):
            for bb in range(w):
                b = b0 + bb
                ox = users[0, node, b] - uav[0, i, b]
                oy = users[1, node, b] - uav[1, i, b]
                oz = users[2, node, b] - uav[2, i, b]
                offsets[i, node, 0, bb] = ox
                offsets[i, node, 1, bb] = oy
                offsets[i, node, 2, bb] = oz
                d2[i, node, bb] = ox * ox + oy * oy + oz * oz
            _gain_row(d2[i, node], gain[i, node], w, F[F_MIN_D2], F[F_EXPONENT])
        for other in range(n):  # the UAV-UAV gains are never used
            for bb in range(w):
                b = b0 + bb
                ox = uav[0, other, b] - uav[0, i, b]
                oy = uav[1, other, b] - uav[1, i, b]
                oz = uav[2, other, b] - uav[2, i, b]
                offsets[i, nu + other, 0, bb] = ox
                offsets[i, nu + other, 1, bb] = oy
                offsets[i, nu + other, 2, bb] = oz
                squared = ox * ox + oy * oy + oz * oz
                d2[i, nu + other, bb] = np.inf if other == i else squared
    for pair in range(c):  # jamming at the destinations, then at the UAVs
        _jamming(F, JAMMERS, users, c + pair, b0, w, jam[pair], nearest)
    for i in range(n):
        _jamming(F, JAMMERS, uav, i, b0, w, jam[c + i], nearest)
        for bb in range(w):
            jammer_d2[b0 + bb, i] = nearest[bb]


@_jit
def _safety_mask(F, K, RULE, uav, b0, w, geometry, flags, mask, any_alive):
    """safety.MoveRule for each of the 6 moves of each UAV; ``any_alive`` of each world."""
    offsets, d2 = geometry[0], geometry[1]
    alive, allowed, closest = flags
    n, p, nu = K[K_UAVS], K[K_LEVELS], 2 * K[K_PAIRS]
    check_spacing = K[K_MASK] != 0 and n > 1
    for bb in range(w):
        any_alive[b0 + bb] = False
    for i in range(n):
        for bb in range(w):
            alive[bb] = uav[3, i, b0 + bb] > 0
            any_alive[b0 + bb] = any_alive[b0 + bb] | alive[bb]
            for a in range(p):
                mask[b0 + bb, i, a] = True  # Stay, at any power
        for move in range(6):
            axis, sign, bound = int(RULE[move, 0]), RULE[move, 1], RULE[move, 2]
            limit = RULE[move, 3]
            for bb in range(w):
                allowed[bb] = uav[axis, i, b0 + bb] * sign + bound <= limit
            if check_spacing:
                along, factor, squared_move = int(RULE[move, 4]), RULE[move, 5], RULE[move, 6]
                for bb in range(w):
                    closest[bb] = np.inf
                for other in range(n):
                    for bb in range(w):
                        moved = (offsets[i, nu + other, along, bb] * factor
                                 + (d2[i, nu + other, bb] + squared_move))
                        closest[bb] = min(closest[bb], moved)
                for bb in range(w):
                    allowed[bb] = allowed[bb] & (closest[bb] >= F[F_CLEARANCE])
            for bb in range(w):
                ok = allowed[bb] & alive[bb]
                for a in range(p):
                    mask[b0 + bb, i, (move + 1) * p + a] = ok


@_inline
def _rank(bits, first, count, low, w, keys, rank):
    """
    Each entry's place in world.nearest_indices' order, in each of the block's worlds.

    ``rank[j, bb]`` is how many of the packed keys of rows ``first .. first + count`` of
    ``bits`` (non-negative floats' bits) are smaller than row ``first + j``'s, in world bb:
    the keys are distinct, so the ranks are the order a sort gives, found by comparisons
    the compiler runs across worlds instead of a sort's branches.
    """
    for j in range(count):
        for bb in range(w):
            keys[j, bb] = (bits[first + j, bb] & ~low) | j
    for j in range(count):
        for bb in range(w):
            rank[j, bb] = 0
        for v in range(count):
            for bb in range(w):
                rank[j, bb] += 1 if keys[v, bb] < keys[j, bb] else 0


@_jit
def _observe_block(F, K, MOVES, RULE, JAMMERS, uav, users, b0, w, scratch, obs, state, mask,
                   jammer_d2, any_alive):
    """
    Geometry, gains, jamming, safety mask, o_i and s of worlds ``b0 .. b0 + w``.

    world.py's ``_refresh``: fills the block's scratch geometry and the rows ``b0 .. b0 + w``
    of ``obs``, ``state``, ``mask``, ``jammer_d2`` and ``any_alive``.
    """
    geometry, sort = scratch[0], scratch[1]
    _geometry(F, K, JAMMERS, uav, users, b0, w, geometry, jammer_d2)
    _safety_mask(F, K, RULE, uav, b0, w, geometry, scratch[2], mask, any_alive)
    offsets, d2_bits = geometry[0], geometry[5]
    keys, rank, rank_uavs, mid, mid_bits = sort[:5]
    n, c = K[K_UAVS], K[K_PAIRS]
    nu = 2 * c
    see_uavs = K[K_OBS_UAVS] > 0 and (K[K_OBS_PAIRS] or K[K_EXTENDED])
    for i in range(n):  # the order of the users (or pairs) and UAVs, then o_i world by world
        if K[K_OBS_PAIRS]:
            for pair in range(c):
                for bb in range(w):
                    mx = 0.5 * (offsets[i, pair, 0, bb] + offsets[i, c + pair, 0, bb])
                    my = 0.5 * (offsets[i, pair, 1, bb] + offsets[i, c + pair, 1, bb])
                    mid[pair, bb] = np.sqrt(mx * mx + my * my)
            _rank(mid_bits, 0, c, K[K_LOW_PAIRS], w, keys, rank)
        else:
            _rank(d2_bits[i], 0, nu, K[K_LOW_USERS], w, keys, rank)
        if see_uavs:
            _rank(d2_bits[i], nu, n, K[K_LOW_UAVS], w, keys, rank_uavs)
        for bb in range(w):
            _observe_uav(K, i, b0 + bb, bb, geometry, sort, obs, uav)
    # Read once: a store into state may alias K for the compiler, which reloads K after it.
    energy_at, tau_at, users_at = K[K_ENERGY_AT], K[K_TAU_AT], K[K_USERS_AT]
    for i in range(n):  # s: positions, then energies, then tau_stay, then the users
        for axis in range(3):
            for bb in range(w):
                state[b0 + bb, 3 * i + axis] = uav[axis, i, b0 + bb]
        for bb in range(w):
            state[b0 + bb, energy_at + i] = uav[3, i, b0 + bb]
            state[b0 + bb, tau_at + i] = uav[4, i, b0 + bb]
    for u in range(nu):
        for axis in range(3):
            for bb in range(w):
                state[b0 + bb, users_at + 3 * u + axis] = users[axis, u, b0 + bb]


@_inline
def _observe_uav(K, i, b, bb, geometry, sort, obs, uav):
    """UAV i's o_i in world b (column bb of the block's geometry and ranks)."""
    offsets, gain = geometry[0], geometry[2]
    rank, rank_uavs, mid, order = sort[1], sort[2], sort[3], sort[5]
    c = K[K_PAIRS]
    nu, nk = 2 * c, K[K_OBS_USERS]
    for f in range(OWN):  # own state, then the K nearest users (or those K in order)
        obs[b, i, f] = uav[f, i, b]
    if K[K_OBS_PAIRS]:  # every pair, nearest midpoint first (world._pair_observation)
        for pair in range(c):
            order[rank[pair, bb]] = pair
        for slot in range(c):
            pair = order[slot]
            at = OWN + PAIR_WIDTH * slot
            for axis in range(3):
                source, destination = offsets[i, pair, axis, bb], offsets[i, c + pair, axis, bb]
                obs[b, i, at + P_MID + axis] = 0.5 * (source + destination)
                obs[b, i, at + P_SRC + axis] = source
                obs[b, i, at + P_DST + axis] = destination
            obs[b, i, at + P_HORIZONTAL] = mid[pair, bb]
            obs[b, i, at + P_SRC_GAIN] = 10.0 * math.log10(gain[i, pair, bb])
            obs[b, i, at + P_DST_GAIN] = 10.0 * math.log10(gain[i, c + pair, bb])
        _observe_uavs(K, i, b, bb, offsets, obs, rank_uavs, order)
        return
    if K[K_ORDER_BY_INDEX]:  # the K nearest, in index order
        slot = 0
        for u in range(nu):
            order[slot] = u
            slot += 1 if rank[u, bb] < nk else 0
    else:  # nearest first (order[nk] takes the rest)
        for u in range(nu):
            order[min(rank[u, bb], nk)] = u
    for slot in range(nk):
        user, at = order[slot], OWN + USER_WIDTH * slot
        for axis in range(3):
            obs[b, i, at + axis] = offsets[i, user, axis, bb]
        obs[b, i, at + U_GAIN] = 10.0 * math.log10(gain[i, user, bb])
    if K[K_EXTENDED]:
        start = K[K_EXTENDED_AT]
        for slot in range(nk):  # each user's role and its partner's offset
            user = order[slot]
            partner = user + c if user < c else user - c
            at = start + EXTENDED_WIDTH * slot
            obs[b, i, at + E_ROLE] = 1.0 if user < c else -1.0
            for axis in range(3):
                obs[b, i, at + E_PARTNER + axis] = offsets[i, partner, axis, bb]
        _observe_uavs(K, i, b, bb, offsets, obs, rank_uavs, order)


@_inline
def _observe_uavs(K, i, b, bb, offsets, obs, rank_uavs, order):
    """Fill the last 3 M numbers of UAV i's o_i: the offsets of the M nearest other UAVs."""
    n, nu, m = K[K_UAVS], 2 * K[K_PAIRS], K[K_OBS_UAVS]
    if m == 0:
        return
    start = K[K_UAV_AT]
    for other in range(n):  # order[m] takes the rest
        order[min(rank_uavs[other, bb], m)] = other
    for slot in range(m):
        for axis in range(3):
            obs[b, i, start + UAV_WIDTH * slot + axis] = offsets[i, nu + order[slot], axis, bb]


@_jit
def observe(F, K, MOVES, RULE, JAMMERS, uav, users):
    """
    o_i, s, the mask and the nearest-jammer distances at the current positions.

    :return: ``(obs (B, N, obs_dim) float32, state (B, state_dim) float32, mask (B, N, A)
        bool, jammer_d2 (B, N), any_alive (B,) bool)``.
    """
    b_count, n = uav.shape[2], K[K_UAVS]
    obs = np.empty((b_count, n, K[K_OBS_DIM]), dtype=np.float32)
    state = np.empty((b_count, K[K_STATE_DIM]), dtype=np.float32)
    mask = np.empty((b_count, n, 7 * K[K_LEVELS]), dtype=np.bool_)
    jammer_d2 = np.empty((b_count, n))
    any_alive = np.empty(b_count, dtype=np.bool_)
    wide = b_count // BLOCK * BLOCK  # full blocks, then the rest world by world
    if wide:
        scratch = _scratch(K, BLOCK)
        for b0 in range(0, wide, BLOCK):
            _observe_block(F, K, MOVES, RULE, JAMMERS, uav, users, b0, BLOCK, scratch, obs,
                           state, mask, jammer_d2, any_alive)
    if wide < b_count:
        offsets, d2, gain, jam, row, keys = _world_scratch(K)
        for b in range(wide, b_count):
            any_alive[b] = _observe_world(F, K, MOVES, RULE, JAMMERS, uav, users, b, offsets,
                                          d2, gain, jam, jammer_d2, obs, state, mask, row,
                                          keys)
    return obs, state, mask, jammer_d2, any_alive


# -------------------------------------------------------------------------- radio
@_jit
def _radio(F, K, gain, jam, tx_power, alive, without, b0, w, radio):
    """
    Associate and rate worlds ``b0 .. b0 + w`` (world.py's ``_radio``), ``without`` silent.

    :param alive: ``(N, B)`` who may relay; ``without`` a UAV to treat as not alive
        (marginal credit), or -1.
    :param radio: the block's scratch, written: ``(relay (N, w), load (N, w), assignment
        (C, w), ul, dl, score (N, C, w), ul_other (N, w), dl_heard (C, w), uav_rate (N, w),
        any_relay (w,), value (w,), throughput (w,): the team's in Mbit/s, rates (3, C, w):
        uplink, downlink and pair rate)``.
    """
    _associate(F, K, gain, tx_power, alive, without, b0, w, radio)
    _rates(F, K, jam, w, radio)


@_inline
def _associate(F, K, gain, tx_power, alive, without, b0, w, radio):
    """Write the block's hop signals, each pair's relay (pairs in index order), the loads."""
    relay, load, assignment, ul, dl, score = radio[:6]
    any_relay, value = radio[9], radio[10]
    n, c = K[K_UAVS], K[K_PAIRS]
    user_tx = F[F_USER_TX]
    for bb in range(w):
        any_relay[bb] = False
    for i in range(n):
        for bb in range(w):
            ok = alive[i, b0 + bb] & (i != without)
            relay[i, bb] = ok
            any_relay[bb] = any_relay[bb] | ok
            load[i, bb] = 0
        for pair in range(c):
            for bb in range(w):
                up = user_tx * gain[i, pair, bb]
                down = tx_power[i, b0 + bb] * gain[i, c + pair, bb]
                ul[i, pair, bb] = up
                dl[i, pair, bb] = down
                score[i, pair, bb] = min(up, down) if relay[i, bb] else -np.inf
    max_pairs = K[K_MAX_PAIRS]
    for pair in range(c):  # pairs in index order; first best UAV (argmax) on ties
        if K[K_CAPACITY]:
            for i in range(n):
                for bb in range(w):
                    s = score[i, pair, bb] if load[i, bb] < max_pairs else -np.inf
                    if i == 0 or s > value[bb]:
                        assignment[pair, bb] = i
                        value[bb] = s
            for bb in range(w):
                if not np.isfinite(value[bb]):
                    assignment[pair, bb] = -1
        else:
            for bb in range(w):
                assignment[pair, bb] = 0
                value[bb] = score[0, pair, bb]
            for i in range(1, n):
                for bb in range(w):
                    if score[i, pair, bb] > value[bb]:
                        assignment[pair, bb] = i
                        value[bb] = score[i, pair, bb]
            for bb in range(w):
                if not any_relay[bb]:
                    assignment[pair, bb] = -1
        for i in range(n):
            for bb in range(w):
                load[i, bb] += 1 if assignment[pair, bb] == i else 0


@_inline
def _rates(F, K, jam, w, radio):
    """Write the block's co-channel interference, every hop's rate, the team's Mbit/s."""
    load, assignment, ul, dl = radio[1:5]
    ul_other, dl_heard, uav_rate = radio[6:9]
    value, throughput, rates = radio[10:]
    n, c = K[K_UAVS], K[K_PAIRS]
    for i in range(n):  # uplink co-channel: the sources of other UAVs' pairs
        for bb in range(w):
            ul_other[i, bb] = 0.0  # the total for now
            value[bb] = 0.0  # UAV i's own
        for pair in range(c):
            for bb in range(w):
                ul_other[i, bb] += ul[i, pair, bb]
                value[bb] += ul[i, pair, bb] if assignment[pair, bb] == i else 0.0
        for bb in range(w):
            ul_other[i, bb] = ul_other[i, bb] - value[bb]
    for pair in range(c):  # downlink co-channel: every relaying UAV
        for bb in range(w):
            dl_heard[pair, bb] = 0.0
        for i in range(n):
            for bb in range(w):
                dl_heard[pair, bb] += dl[i, pair, bb] if load[i, bb] > 0 else 0.0
    for i in range(n):
        for bb in range(w):
            uav_rate[i, bb] = 0.0
    for bb in range(w):
        throughput[bb] = 0.0
    bandwidth, noise = F[F_BANDWIDTH], F[F_NOISE]
    for pair in range(c):
        for bb in range(w):
            best = assignment[pair, bb]
            if best < 0:
                rates[0, pair, bb] = 0.0
                rates[1, pair, bb] = 0.0
                rates[2, pair, bb] = 0.0
                continue
            share = bandwidth / max(load[best, bb], 1)
            interference_up = ul_other[best, bb] + jam[c + best, bb]
            interference_down = dl_heard[pair, bb] - dl[best, pair, bb] + jam[pair, bb]
            up = _hop_rate(share, ul[best, pair, bb], interference_up, noise)
            down = _hop_rate(share, dl[best, pair, bb], interference_down, noise)
            rate = min(up, down)
            rates[0, pair, bb] = up
            rates[1, pair, bb] = down
            rates[2, pair, bb] = rate
            throughput[bb] += rate
            uav_rate[best, bb] += rate
    for bb in range(w):
        throughput[bb] = throughput[bb] / 1e6


# --------------------------------------------------------------------------- step
@_inline
def _rewards(F, K, weights, d2, b, relaying, flight, global_reward, global_terms,
             individual_terms, throughput, uav_throughput, load, collision, penalty,
             cooperation, weighted):
    """
    Write world b's P_col, collision, R_coop, global terms, R_t and individual terms.

    The credit term is the UAV's own throughput; marginal credit replaces it afterwards.

    :param d2: world b's ``(N, 2C + N)`` squared distances; ``relaying`` how many UAVs relay.
    """
    n, c = K[K_UAVS], K[K_PAIRS]
    users_at = 2 * c
    risk_range = F[F_RISK] - F[F_COLLISION]
    team = throughput[b]
    # P_col over UAV pairs i < j, any collision, the spacing part of R_coop.
    hit, risk_sum = False, 0.0
    for i in range(n):
        for j in range(i + 1, n):
            dist = math.sqrt(d2[i, users_at + j])
            hit = hit or dist < F[F_COLLISION]
            risk_sum += min(max((F[F_RISK] - dist) / risk_range, 0.0), 1.0)
    spacing = 1.0
    if n > 1:
        spacing = 0.0
        for i in range(n):
            nearest = np.inf
            for j in range(n):
                nearest = min(nearest, d2[i, users_at + j])
            spacing += math.tanh(math.sqrt(nearest) / F[F_SPACING])
        spacing /= n
    coop = 0.5 * (relaying / min(n, c) + spacing)
    collision[b], penalty[b], cooperation[b] = hit, risk_sum, coop
    global_terms[b, 0], global_terms[b, 1] = team, coop
    global_terms[b, 2], global_terms[b, 3] = risk_sum, flight[b]
    # reward_terms.weighted_rewards, the one formula of R_t, for one world.
    global_reward[b] = (weights[0] * team + weights[1] * coop
                        - weights[2] * risk_sum - weights[3] * flight[b])
    weighted[0, b], weighted[1, b] = weights[0] * team, weights[1] * coop  # info's terms
    weighted[2, b], weighted[3, b] = -weights[2] * risk_sum, -weights[3] * flight[b]
    for i in range(n):
        individual_terms[b, i, 0] = uav_throughput[b, i]
        individual_terms[b, i, 1] = min(load[b, i], F[F_FAIR]) / F[F_FAIR]
        individual_terms[b, i, 2] = risk_sum


@_inline
def _individual_rewards(K, weights, b, individual_terms, individual):
    """reward_terms.weighted_rewards' r_i of world b."""
    for i in range(K[K_UAVS]):
        individual[b, i] = (weights[4] * individual_terms[b, i, 0]
                            + weights[5] * individual_terms[b, i, 1]
                            - weights[6] * individual_terms[b, i, 2])


@_jit
def _step_block(F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
                flight, b0, w, scratch, out):
    """
    Observe, relay and reward worlds ``b0 .. b0 + w`` after their moves (``step``'s body).

    :param out: ``step``'s output arrays, in its return order (from ``obs`` to
        ``weighted``, without ``safe``, ``masked`` and ``flight``); rows ``b0 .. b0 + w``
        are written.
    """
    geometry, radio = scratch[0], scratch[3]
    d2, gain, jam = geometry[1], geometry[2], geometry[3]
    block_load, block_assignment, uav_rate, team, rates = \
        radio[1], radio[2], radio[8], radio[11], radio[12]
    n, c = K[K_UAVS], K[K_PAIRS]
    (obs, state, new_mask, jammer_d2, any_alive, truncated, global_reward, individual,
     global_terms, individual_terms, uplink, downlink, pair_rate, throughput, uav_throughput,
     assignment, load) = out[:17]
    _observe_block(F, K, MOVES, RULE, JAMMERS, uav, users, b0, w, scratch, obs, state,
                   new_mask, jammer_d2, any_alive)
    _radio(F, K, gain, jam, tx_power, alive, -1, b0, w, radio)
    for bb in range(w):
        b = b0 + bb
        truncated[b] = step_count[b] >= K[K_EPISODE_LENGTH] and any_alive[b]
        throughput[b] = team[bb]
        for pair in range(c):
            assignment[b, pair] = block_assignment[pair, bb]
            uplink[b, pair] = rates[0, pair, bb]
            downlink[b, pair] = rates[1, pair, bb]
            pair_rate[b, pair] = rates[2, pair, bb]
        relaying = 0
        for i in range(n):
            load[b, i] = block_load[i, bb]
            relaying += block_load[i, bb] > 0
            uav_throughput[b, i] = uav_rate[i, bb] / 1e6
        _rewards(F, K, weights, d2[:, :, bb], b, relaying, flight, global_reward,
                 global_terms, individual_terms, throughput, uav_throughput, load,
                 out[17], out[18], out[19], out[20])
    if K[K_MARGINAL]:  # what the team would lose without UAV i
        for i in range(n):
            _radio(F, K, gain, jam, tx_power, alive, i, b0, w, radio)
            for bb in range(w):
                individual_terms[b0 + bb, i, 0] = throughput[b0 + bb] - team[bb]
    for bb in range(w):
        _individual_rewards(K, weights, b0 + bb, individual_terms, individual)


@_inline
def _move(F, K, MOVES, power_levels, uav, users, waypoints, convoy_offset, tx_power, keys,
          step_count, actions, mask):
    """
    Mask the actions and move the UAVs and the users (world.py's ``_fly``, ``_move_users``).

    :return: ``(safe, masked, flight, alive)``: the applied actions and which of them were
        masked ``(B, N)``, P_fly ``(B,)``, and which UAVs were alive at the start ``(N, B)``.
    """
    b_count, n, c, p = uav.shape[2], K[K_UAVS], K[K_PAIRS], K[K_LEVELS]
    safe = np.empty((b_count, n), dtype=np.int64)
    masked = np.empty((b_count, n), dtype=np.bool_)
    flight = np.empty(b_count)
    alive = np.empty((n, b_count), dtype=np.bool_)  # at the start of the step
    move_of, level_of = np.empty(7 * p, dtype=np.int64), np.empty(7 * p, dtype=np.int64)
    for a in range(7 * p):  # tables, not two integer divisions per UAV and world
        move_of[a], level_of[a] = a // p, a % p
    for b in range(b_count):  # the safety mask, the moves, their energy (world.py's _fly)
        extra = 0.0
        for i in range(n):
            alive[i, b] = uav[3, i, b] > 0
            a = actions[b, i]
            allowed = mask[b, i, a]
            action = a if allowed else level_of[a]
            safe[b, i], masked[b, i] = action, not allowed
            move, level = move_of[action], level_of[action]
            for axis in range(3):
                uav[axis, i, b] = uav[axis, i, b] + MOVES[move, axis]
            extra += MOVES[move, 3]
            uav[3, i, b] = max(uav[3, i, b] - MOVES[move, 4], 0.0)
            uav[4, i, b] = (uav[4, i, b] + 1.0) * (1.0 if move == 0 else 0.0)
            tx_power[i, b] = power_levels[level] if alive[i, b] else 0.0
        flight[b] = extra / n / F[F_MAX_EXTRA]
    speed = F[F_SPEED]
    if speed > 0:  # random waypoint (world.py's _move_users), new waypoints on arrival
        for u in range(2 * c):
            for b in range(b_count):
                dx = waypoints[0, u, b] - users[0, u, b]
                dy = waypoints[1, u, b] - users[1, u, b]
                dist = math.sqrt(dx * dx + dy * dy)
                reached = dist <= speed
                if not reached:
                    factor = speed / max(dist, 1e-12)
                    dx *= factor
                    dy *= factor
                users[0, u, b] = users[0, u, b] + dx
                users[1, u, b] = users[1, u, b] + dy
                if reached:
                    counter = _WAYPOINT_STREAM + np.uint64(step_count[b])
                    for axis in range(2):
                        slot = np.uint64(u + axis * 2 * c)
                        waypoints[axis, u, b] = (_uniform_at(keys[b], counter, slot)
                                                 * F[F_AREA])
        if K[K_CONVOY]:  # each D_n at its offset from S_n, clipped to the area
            for pair in range(c):
                for b in range(b_count):
                    for axis in range(2):
                        value = users[axis, pair, b] + convoy_offset[axis, pair, b]
                        users[axis, c + pair, b] = min(max(value, 0.0), F[F_AREA])
    return safe, masked, flight, alive


@_inline
def _outputs(K, b_count):
    """Allocate ``step``'s outputs from ``obs`` to ``weighted`` (``_step_block``'s ``out``)."""
    n, c, p = K[K_UAVS], K[K_PAIRS], K[K_LEVELS]
    obs = np.empty((b_count, n, K[K_OBS_DIM]), dtype=np.float32)
    state = np.empty((b_count, K[K_STATE_DIM]), dtype=np.float32)
    new_mask = np.empty((b_count, n, 7 * p), dtype=np.bool_)
    jammer_d2 = np.empty((b_count, n))
    any_alive = np.empty(b_count, dtype=np.bool_)
    truncated = np.empty(b_count, dtype=np.bool_)
    uplink, downlink, pair_rate = np.empty((b_count, c)), np.empty((b_count, c)), \
        np.empty((b_count, c))
    assignment = np.empty((b_count, c), dtype=np.int64)
    load = np.empty((b_count, n), dtype=np.int64)
    throughput, uav_throughput = np.empty(b_count), np.empty((b_count, n))
    collision = np.empty(b_count, dtype=np.bool_)
    penalty, cooperation = np.empty(b_count), np.empty(b_count)
    global_terms, individual_terms = np.empty((b_count, 4)), np.empty((b_count, n, 3))
    global_reward, individual = np.empty(b_count), np.empty((b_count, n))
    weighted = np.empty((4, b_count))
    return (obs, state, new_mask, jammer_d2, any_alive, truncated, global_reward, individual,
            global_terms, individual_terms, uplink, downlink, pair_rate, throughput,
            uav_throughput, assignment, load, collision, penalty, cooperation, weighted)


@_inline
def _finish(F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
            flight, wide, out):
    """
    Step the worlds from ``wide`` on world by world (``step``'s tail after its blocks).

    :return: ``(jammer_distance, energy)`` ``(B, N)`` of every world (info's
        ``jammer_distance_m`` and ``energy_j``).
    """
    b_count, n, c = uav.shape[2], K[K_UAVS], K[K_PAIRS]
    (obs, state, new_mask, jammer_d2, any_alive, truncated, global_reward, individual,
     global_terms, individual_terms, uplink, downlink, pair_rate, throughput, uav_throughput,
     assignment, load, collision, penalty, cooperation, weighted) = out
    if wide < b_count:
        # World by world, inlined into its callers: passing the outputs to a compiled
        # function as a tuple cost ~0.3 us per world in reference counts (by hand, B = 16).
        offsets, d2, gain, jam, row, order = _world_scratch(K)
        ul, dl, score = np.empty((n, c)), np.empty((n, c)), np.empty((n, c))
        ul_other, dl_heard, uav_rate = np.empty(n), np.empty(c), np.empty(n)
        scratch_load = np.empty(n, dtype=np.int64)
        scratch_assignment, scratch_rates = np.empty(c, dtype=np.int64), np.empty((3, c))
        for b in range(wide, b_count):
            any_alive[b] = _observe_world(F, K, MOVES, RULE, JAMMERS, uav, users, b, offsets,
                                          d2, gain, jam, jammer_d2, obs, state, new_mask, row,
                                          order)
            truncated[b] = step_count[b] >= K[K_EPISODE_LENGTH] and any_alive[b]
            team = _radio_world(F, K, gain, jam, tx_power, alive, -1, b, load[b],
                                assignment[b], ul, dl, score, ul_other, dl_heard, uplink[b],
                                downlink[b], pair_rate[b], uav_rate)
            throughput[b] = team
            relaying = 0
            for i in range(n):
                relaying += load[b, i] > 0
                uav_throughput[b, i] = uav_rate[i] / 1e6
            _rewards(F, K, weights, d2, b, relaying, flight, global_reward, global_terms,
                     individual_terms, throughput, uav_throughput, load, collision, penalty,
                     cooperation, weighted)
            if K[K_MARGINAL]:  # what the team would lose without UAV i
                for i in range(n):
                    individual_terms[b, i, 0] = team - _radio_world(
                        F, K, gain, jam, tx_power, alive, i, b, scratch_load,
                        scratch_assignment, ul, dl, score, ul_other, dl_heard,
                        scratch_rates[0], scratch_rates[1], scratch_rates[2], uav_rate)
            _individual_rewards(K, weights, b, individual_terms, individual)
    jammer_distance, energy = np.empty((b_count, n)), np.empty((b_count, n))
    for b in range(b_count):  # info's jammer_distance_m and energy_j
        for i in range(n):
            jammer_distance[b, i] = math.sqrt(jammer_d2[b, i])
            energy[b, i] = uav[3, i, b]
    return jammer_distance, energy


@_inline
def _ordered(out, safe, masked, flight, jammer_distance, energy):
    """Return ``step``'s outputs in its documented order."""
    return (out[:10] + (safe, masked) + out[10:20]
            + (flight, out[20], jammer_distance, energy))


@_jit
def step(F, K, MOVES, RULE, JAMMERS, power_levels, weights, uav, users, waypoints,
         convoy_offset, tx_power, keys, step_count, actions, mask):
    """
    One step of every world: world.py's ``step`` after its argument checks.

    :param weights: the reward weights in ``reward_terms.WEIGHT_NAMES`` order.
    :param step_count: ``(B,)`` the step counters, already advanced (as world.py does
        before moving the users).
    :param actions: ``(B, N)`` int64 actions in ``[0, A)`` (checked by the caller),
        ``mask`` ``(B, N, A)`` the mask they meet.
    :return: ``(obs, state, mask, jammer_d2,
        any_alive, truncated, global_reward, individual, global_terms, individual_terms,
        safe, masked, uplink, downlink, pair_rate, throughput, uav_throughput,
        assignment, load, collision, collision_penalty, cooperation, flight_penalty,
        weighted, jammer_distance, energy)``, batch-first but ``weighted`` ``(4, B)``: the
        weighted global terms (info's ``reward_throughput`` ... ``reward_flight``), the
        last two info's ``jammer_distance_m`` and ``energy_j``. Updates the state arrays in
        place.
    """
    safe, masked, flight, alive = _move(F, K, MOVES, power_levels, uav, users, waypoints,
                                        convoy_offset, tx_power, keys, step_count, actions,
                                        mask)
    out = _outputs(K, uav.shape[2])
    wide = uav.shape[2] // BLOCK * BLOCK  # full blocks, then the rest world by world
    if wide:
        scratch = _scratch(K, BLOCK)
        for b0 in range(0, wide, BLOCK):
            _step_block(F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power,
                        step_count, alive, flight, b0, BLOCK, scratch, out)
    jammer_distance, energy = _finish(F, K, MOVES, RULE, JAMMERS, weights, uav, users,
                                      tx_power, step_count, alive, flight, wide, out)
    return _ordered(out, safe, masked, flight, jammer_distance, energy)


@_jit
def step_start(F, K, MOVES, power_levels, uav, users, waypoints, convoy_offset, tx_power,
               keys, step_count, actions, mask):
    """
    ``step`` in three calls, so that threads can share its blocks: the moves first.

    ``step_start``, then ``step_blocks`` over disjoint ranges of full blocks (any order, any
    threads: a block writes only its own worlds' rows), then ``step_finish`` give the very
    bits ``step`` gives. Returns ``(safe, masked, flight, alive, out)``.
    """
    safe, masked, flight, alive = _move(F, K, MOVES, power_levels, uav, users, waypoints,
                                        convoy_offset, tx_power, keys, step_count, actions,
                                        mask)
    return safe, masked, flight, alive, _outputs(K, uav.shape[2])


@_jit
def step_blocks(F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
                flight, first, stop, out):
    """Step the full blocks of worlds ``first .. stop`` (multiples of BLOCK) into ``out``."""
    scratch = _scratch(K, BLOCK)
    for b0 in range(first, stop, BLOCK):
        _step_block(F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power, step_count,
                    alive, flight, b0, BLOCK, scratch, out)


@_jit
def step_finish(F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
                flight, wide, out, safe, masked):
    """Step the worlds from ``wide`` on alone; return what ``step`` returns."""
    jammer_distance, energy = _finish(F, K, MOVES, RULE, JAMMERS, weights, uav, users,
                                      tx_power, step_count, alive, flight, wide, out)
    return _ordered(out, safe, masked, flight, jammer_distance, energy)


@_jit
def first_outside(actions, count):
    """Return the flat index of the first action outside ``[0, count)``, or -1 if none is."""
    flat = actions.reshape(-1)
    for j in range(flat.size):
        if flat[j] < 0 or flat[j] >= count:
            return j
    return -1
