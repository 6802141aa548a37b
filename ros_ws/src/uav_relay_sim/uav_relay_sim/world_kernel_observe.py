"""
The compiled world's o_i and s: the order of the observed users, pairs and UAVs, and writing.

The per-world code orders by sorting (``world_kernel_base.nearest``), the block code by
ranking across the block's worlds (``_rank``); both then write o_i through the same
writers (``write_*``), which read the geometry scratch at world column ``bb`` (the
per-world scratch has one column, 0), and put each number where the world's
ObservationLayout says (its offsets packed into ``K``).
"""

import math

import numpy as np
from uav_relay_sim.world_kernel_base import (BLOCK, block_scratch, E_PARTNER, E_ROLE,
                                             EXTENDED_WIDTH, inline, jit, K_ENERGY_AT,
                                             K_EXTENDED, K_EXTENDED_AT, K_LEVELS, K_LOW_PAIRS,
                                             K_LOW_UAVS, K_LOW_USERS, K_OBS_DIM, K_OBS_PAIRS,
                                             K_OBS_UAVS, K_OBS_USERS, K_ORDER_BY_INDEX,
                                             K_PAIR_AT, K_PAIRS, K_PAIRS_BY_INDEX, K_STATE_DIM,
                                             K_TAU_AT, K_UAV_AT, K_UAVS, K_USER_AT, K_USERS_AT,
                                             nearest,
                                             OWN, P_DST, P_DST_GAIN, P_HORIZONTAL, P_MID, P_SRC,
                                             P_SRC_GAIN, PAIR_WIDTH, sort_small, U_GAIN,
                                             UAV_WIDTH, USER_WIDTH, world_scratch)
from uav_relay_sim.world_kernel_geometry import (geometry_block, geometry_world, jamming_world,
                                                 mask_block, mask_world)


# -------------------------------------------------------------------------- writers
@inline
def write_users(K, obs, b, i, offsets, gains, bb, order):
    """
    Write UAV i's K observed users ``order[:K]``: their offsets and gains.

    The extended o_i then holds each one's role and its partner's offsets.
    """
    c, nk = K[K_PAIRS], K[K_OBS_USERS]
    # Read once: a store into obs may alias K for the compiler, which reloads K after it.
    user_at, extended, extended_at = K[K_USER_AT], K[K_EXTENDED], K[K_EXTENDED_AT]
    for slot in range(nk):
        user, at = order[slot], user_at + USER_WIDTH * slot
        for axis in range(3):
            obs[b, i, at + axis] = offsets[i, user, axis, bb]
        obs[b, i, at + U_GAIN] = 10.0 * math.log10(gains[i, user, bb])
    if extended:
        for slot in range(nk):
            user = order[slot]
            partner = user + c if user < c else user - c
            at = extended_at + EXTENDED_WIDTH * slot
            obs[b, i, at + E_ROLE] = 1.0 if user < c else -1.0
            for axis in range(3):
                obs[b, i, at + E_PARTNER + axis] = offsets[i, partner, axis, bb]


@inline
def write_pairs(K, obs, b, i, offsets, gains, bb, order):
    """UAV i's PAIR_FEATURES of every pair, in ``order`` (nearest first, or pair order)."""
    c = K[K_PAIRS]
    pair_at = K[K_PAIR_AT]
    for slot in range(c):
        pair = order[slot]
        at = pair_at + PAIR_WIDTH * slot
        for axis in range(3):
            source, destination = offsets[i, pair, axis, bb], offsets[i, c + pair, axis, bb]
            obs[b, i, at + P_MID + axis] = 0.5 * (source + destination)
            obs[b, i, at + P_SRC + axis] = source
            obs[b, i, at + P_DST + axis] = destination
        obs[b, i, at + P_HORIZONTAL] = midpoint_distance(offsets, i, c, pair, bb)
        obs[b, i, at + P_SRC_GAIN] = 10.0 * math.log10(gains[i, pair, bb])
        obs[b, i, at + P_DST_GAIN] = 10.0 * math.log10(gains[i, c + pair, bb])


@inline
def write_uavs(K, obs, b, i, offsets, bb, order):
    """UAV i's M nearest other UAVs ``order[:M]``: their offsets, the last 3 M of o_i."""
    nu, m = 2 * K[K_PAIRS], K[K_OBS_UAVS]
    start = K[K_UAV_AT]
    for slot in range(m):
        for axis in range(3):
            obs[b, i, start + UAV_WIDTH * slot + axis] = offsets[i, nu + order[slot], axis, bb]


@inline
def write_state(K, uav, users, b, state):
    """World b's s: positions, then energies, then tau_stay, then the users."""
    n, nu = K[K_UAVS], 2 * K[K_PAIRS]
    # Read once: a store into state may alias K for the compiler, which reloads K after it.
    energy_at, tau_at, users_at = K[K_ENERGY_AT], K[K_TAU_AT], K[K_USERS_AT]
    for i in range(n):
        for axis in range(3):
            state[b, 3 * i + axis] = uav[axis, i, b]
        state[b, energy_at + i] = uav[3, i, b]
        state[b, tau_at + i] = uav[4, i, b]
    for u in range(nu):
        for axis in range(3):
            state[b, users_at + 3 * u + axis] = users[axis, u, b]


@inline
def midpoint_distance(offsets, i, c, pair, bb):
    """Return the horizontal distance from UAV i to pair's midpoint (world column bb)."""
    mx = 0.5 * (offsets[i, pair, 0, bb] + offsets[i, c + pair, 0, bb])
    my = 0.5 * (offsets[i, pair, 1, bb] + offsets[i, c + pair, 1, bb])
    return np.sqrt(mx * mx + my * my)


# ---------------------------------------------------------------------- one world
@jit
def observe_world(F, K, RULE, JAMMERS, uav, users, b, scratch, jammer_d2, obs, state, mask):
    """
    World b's geometry, gains, jamming, safety mask, o_i and s.

    Writes the scratch (``world_kernel_base.world_scratch``: offsets (N, 2C + N, 3, 1), d2
    (N, 2C + N, 1), gains (N, 2C, 1): the user links, jam (C + N,): at the destinations,
    then the UAVs) and world b's rows of ``jammer_d2``, ``obs``, ``state`` and ``mask``.
    Returns whether any UAV is alive. The 'pairs' and the UAVs' entries are calls, not
    inlined: this function's code stays that of the 'paper' o_i (smaller, faster).
    """
    offsets, d2, gains, jam, row, keys = scratch
    geometry_world(F, K, uav, users, b, offsets, d2, gains)
    jamming_world(F, K, JAMMERS, uav, users, b, jam, jammer_d2)
    any_alive = mask_world(F, K, RULE, uav, b, offsets, d2, mask)
    n, nu, nk = K[K_UAVS], 2 * K[K_PAIRS], K[K_OBS_USERS]
    for i in range(n):
        for f in range(OWN):  # own state, then the users (or pairs), then the UAVs
            obs[b, i, f] = uav[f, i, b]
        if K[K_OBS_PAIRS]:
            _pairs_world(K, obs, b, i, offsets, gains, row, keys)
        else:
            for u in range(nu):
                row[u] = d2[i, u, 0]
            nearest(row, keys, nu, K[K_LOW_USERS])
            if K[K_ORDER_BY_INDEX]:  # the K nearest, in index order
                sort_small(keys, nk)
            write_users(K, obs, b, i, offsets, gains, 0, keys)
        if K[K_OBS_UAVS] > 0 and (K[K_OBS_PAIRS] or K[K_EXTENDED]):
            _uavs_world(K, obs, b, i, offsets, d2, row, keys)
    write_state(K, uav, users, b, state)
    return any_alive


@jit
def _pairs_world(K, obs, b, i, offsets, gains, row, keys):
    """UAV i's pairs in world b, nearest first or in pair order (called, not inlined)."""
    c = K[K_PAIRS]
    if K[K_PAIRS_BY_INDEX]:
        for pair in range(c):
            keys[pair] = pair
    else:
        for pair in range(c):
            row[pair] = midpoint_distance(offsets, i, c, pair, 0)
        nearest(row, keys, c, K[K_LOW_PAIRS])
    write_pairs(K, obs, b, i, offsets, gains, 0, keys)


@jit
def _uavs_world(K, obs, b, i, offsets, d2, row, keys):
    """UAV i's M nearest other UAVs in world b (called, not inlined: see above)."""
    n, nu = K[K_UAVS], 2 * K[K_PAIRS]
    for other in range(n):
        row[other] = d2[i, nu + other, 0]
    nearest(row, keys, n, K[K_LOW_UAVS])
    write_uavs(K, obs, b, i, offsets, 0, keys)


# ---------------------------------------------------------------- a block of worlds
@inline
def _rank(bits, first, count, low, w, keys, rank):
    """
    Each entry's place in world_numpy.nearest_indices' order, in each of the block's worlds.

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


@jit
def observe_block(F, K, RULE, JAMMERS, uav, users, b0, w, scratch, obs, state, mask,
                  jammer_d2, any_alive):
    """
    Geometry, gains, jamming, safety mask, o_i and s of worlds ``b0 .. b0 + w``.

    Fills the block's scratch geometry and the rows ``b0 .. b0 + w`` of ``obs``,
    ``state``, ``mask``, ``jammer_d2`` and ``any_alive``.
    """
    geometry, sort = scratch[0], scratch[1]
    geometry_block(F, K, JAMMERS, uav, users, b0, w, geometry, jammer_d2)
    mask_block(F, K, RULE, uav, b0, w, geometry, scratch[2], mask, any_alive)
    offsets, d2_bits = geometry[0], geometry[5]
    keys, rank, rank_uavs, mid, mid_bits = sort[:5]
    n, c = K[K_UAVS], K[K_PAIRS]
    nu = 2 * c
    see_uavs = K[K_OBS_UAVS] > 0 and (K[K_OBS_PAIRS] or K[K_EXTENDED])
    for i in range(n):  # the order of the users (or pairs) and UAVs, then o_i world by world
        if K[K_OBS_PAIRS]:
            for pair in range(c):
                for bb in range(w):
                    mid[pair, bb] = midpoint_distance(offsets, i, c, pair, bb)
            _rank(mid_bits, 0, c, K[K_LOW_PAIRS], w, keys, rank)
        else:
            _rank(d2_bits[i], 0, nu, K[K_LOW_USERS], w, keys, rank)
        if see_uavs:
            _rank(d2_bits[i], nu, n, K[K_LOW_UAVS], w, keys, rank_uavs)
        for bb in range(w):
            _observe_uav(K, i, b0 + bb, bb, geometry, sort, obs, uav, see_uavs)
    for bb in range(w):
        write_state(K, uav, users, b0 + bb, state)


@inline
def _observe_uav(K, i, b, bb, geometry, sort, obs, uav, see_uavs):
    """UAV i's o_i in world b (column bb of the block's geometry and ranks)."""
    offsets, gains = geometry[0], geometry[2]
    rank, rank_uavs, order = sort[1], sort[2], sort[5]
    n, c = K[K_UAVS], K[K_PAIRS]
    nu, nk = 2 * c, K[K_OBS_USERS]
    for f in range(OWN):  # own state, then the users (or pairs), then the UAVs
        obs[b, i, f] = uav[f, i, b]
    if K[K_OBS_PAIRS]:
        by_index = K[K_PAIRS_BY_INDEX]
        for pair in range(c):
            order[pair if by_index else rank[pair, bb]] = pair
        write_pairs(K, obs, b, i, offsets, gains, bb, order)
    else:
        if K[K_ORDER_BY_INDEX]:  # the K nearest, in index order
            slot = 0
            for u in range(nu):
                order[slot] = u
                slot += 1 if rank[u, bb] < nk else 0
        else:  # nearest first (order[nk] takes the rest)
            for u in range(nu):
                order[min(rank[u, bb], nk)] = u
        write_users(K, obs, b, i, offsets, gains, bb, order)
    if see_uavs:
        m = K[K_OBS_UAVS]
        for other in range(n):  # order[m] takes the rest
            order[min(rank_uavs[other, bb], m)] = other
        write_uavs(K, obs, b, i, offsets, bb, order)


# --------------------------------------------------------------------- entry point
@jit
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
        scratch = block_scratch(K, BLOCK)
        for b0 in range(0, wide, BLOCK):
            observe_block(F, K, RULE, JAMMERS, uav, users, b0, BLOCK, scratch, obs, state,
                          mask, jammer_d2, any_alive)
    if wide < b_count:
        scratch = world_scratch(K)
        for b in range(wide, b_count):
            any_alive[b] = observe_world(F, K, RULE, JAMMERS, uav, users, b, scratch,
                                         jammer_d2, obs, state, mask)
    return obs, state, mask, jammer_d2, any_alive
