"""
The world step compiled with numba: the numpy backend's arithmetic, written as loops.

``RelayWorld(..., kernel='numba')`` (or ``UAV_WORLD_KERNEL=numba``) runs each step as one
call of ``step`` (and each reset or placement as one call of ``observe``) through
``world_backend.KernelBackend``; the numpy backend (``world_numpy``) stays the reference
and the default, and ``tests/test_world_kernel.py`` checks that the two agree. They agree
exactly on everything decided by comparisons (the safety mask, the applied actions,
positions, energies, waypoints, the association, which users each UAV observes and in which
order) because those are the same IEEE operations in the same order, and on the float32
observations; rates and rewards agree to 1e-12 relative, not always to the last bit,
because numpy may take log2/log10/tanh from its own SIMD library and adds some short axes
pairwise, where these loops call the C library and add in index order.

Every function takes the world's batch-last arrays (``(3, N, B)`` positions and so on, see
``world_state.WorldState``) and works through the worlds in blocks of ``BLOCK``: within a
block the world index is the innermost loop over scratch laid out world-last, so the
compiler runs the geometry, the safety mask and the association as SIMD loops over worlds
(what the numpy backend gets from its batch-last layout). The nearest users are ranked by
comparisons across worlds instead of sorted world by world; writing o_i and the log2/log10
calls go world by world. Each world's arithmetic is the same in any block, so world b's
result never depends on the others or on the block size. The worlds after the last full
block (all of them when B < BLOCK) go through compact per-world code, because a block's
loops run at a width of one cost more than a whole step of one world; a test checks that
both give world b the same bits.

The parts: ``world_kernel_base`` (packed constants' indices, scratch, scalar formulas),
``world_kernel_geometry`` (offsets, gains, jamming, safety mask), ``world_kernel_observe``
(o_i and s), ``world_kernel_radio`` (association, rates, reward terms) and this module (the
moves and the entry points). Arguments are plain arrays (numba unboxes a tuple or a
NamedTuple of many fields far more slowly than a few arrays): ``pack_constants`` packs a
world's ``world_constants.WorldConstants`` (with its ``ObservationLayout``) into the vectors
``F`` and ``K`` and three small tables. These modules read those two objects only, never
``world.py``. Compiled code is cached beside them (numba ``cache=True``;
``scripts/setup.sh`` compiles it once), so a process only loads it.
"""

import math

import numpy as np
from uav_relay_sim.world_constants import packing
from uav_relay_sim.world_kernel_base import (
    BLOCK, block_scratch, F_AREA, F_BANDWIDTH, F_CLEARANCE, F_COLLISION, F_EXPONENT, F_FAIR,
    F_MAX_EXTRA, F_MIN_D2, F_NOISE, F_RISK, F_SIZE, F_SPACING, F_SPEED, F_USER_TX,
    inline, jit, K_CAPACITY, K_CONVOY, K_ENERGY_AT, K_EPISODE_LENGTH,
    K_EXTENDED, K_EXTENDED_AT, K_LEVELS, K_LOW_PAIRS, K_LOW_UAVS, K_LOW_USERS, K_MARGINAL,
    K_MASK, K_MAX_PAIRS, K_OBS_DIM, K_OBS_PAIRS, K_OBS_UAVS, K_OBS_USERS, K_ORDER_BY_INDEX,
    K_PAIR_AT, K_PAIRS, K_PAIRS_BY_INDEX, K_SIZE, K_STATE_DIM, K_TAU_AT, K_UAV_AT, K_UAVS,
    K_USER_AT, K_USERS_AT, OWN, uniform_at, WAYPOINT_STREAM, world_scratch)
from uav_relay_sim.world_kernel_observe import observe, observe_block, observe_world
from uav_relay_sim.world_kernel_radio import (individual_rewards, radio_block, radio_world,
                                              rewards)

__all__ = ['BLOCK', 'first_outside', 'observe', 'pack_constants', 'step', 'step_blocks',
           'step_finish', 'step_start']


def pack_constants(constants):
    """Return ``(F, K, MOVES, RULE, JAMMERS)`` of a ``world_constants.WorldConstants``."""
    c, layout = constants.config, constants.layout
    table, clearance_squared = constants.move_rule.table()
    floats = {
        F_AREA: c.area_size_m, F_USER_TX: c.user_tx_power_w, F_BANDWIDTH: c.bandwidth_hz,
        F_NOISE: c.noise_power_w, F_EXPONENT: -0.5 * c.path_loss_exponent,
        F_MIN_D2: c.min_link_distance_m * c.min_link_distance_m,
        F_COLLISION: c.collision_distance_m, F_RISK: c.risk_distance_m,
        F_SPACING: c.ideal_spacing_m, F_SPEED: c.user_speed_m_per_step,
        F_FAIR: constants.fair_share, F_MAX_EXTRA: constants.max_extra,
        F_CLEARANCE: clearance_squared}
    integers = {
        K_UAVS: c.num_uavs, K_PAIRS: c.num_pairs, K_LEVELS: len(constants.power_levels),
        K_OBS_USERS: c.obs_num_users, K_OBS_UAVS: layout.uavs,
        K_ORDER_BY_INDEX: c.obs_order == 'index', K_EXTENDED: c.obs_mode == 'extended',
        K_CAPACITY: c.max_pairs_per_uav < c.num_pairs, K_MAX_PAIRS: c.max_pairs_per_uav,
        K_MARGINAL: c.credit == 'marginal', K_CONVOY: constants.convoy,
        K_MASK: bool(c.safety_mask), K_LOW_USERS: packing(2 * c.num_pairs)[0],
        K_LOW_UAVS: packing(c.num_uavs)[0], K_LOW_PAIRS: packing(c.num_pairs)[0],
        K_EPISODE_LENGTH: c.episode_length, K_OBS_PAIRS: c.obs_mode == 'pairs',
        K_OBS_DIM: layout.obs_dim, K_STATE_DIM: layout.state_dim,
        K_USER_AT: layout.user_at, K_EXTENDED_AT: layout.extended_at,
        K_PAIR_AT: layout.pair_at, K_UAV_AT: layout.uav_at, K_ENERGY_AT: layout.energy_at,
        K_TAU_AT: layout.tau_stay_at, K_USERS_AT: layout.users_at,
        K_PAIRS_BY_INDEX: c.obs_pair_order == 'index'}
    assert layout.own == OWN, 'o_i opens with world_layout.OWN_FEATURES'
    f, i = np.zeros(F_SIZE), np.zeros(K_SIZE, dtype=np.int64)
    f[list(floats)] = list(floats.values())
    i[list(integers)] = list(integers.values())
    moves = np.column_stack((constants.moves, constants.extra_energy, constants.move_cost))
    jammers = np.column_stack((constants.jammers, constants.jammer_power.reshape(-1)))
    return (f, i, np.ascontiguousarray(moves, dtype=np.float64), table,
            np.ascontiguousarray(jammers, dtype=np.float64).reshape(-1, 4))


# ---------------------------------------------------------------------- the moves
@inline
def _fly(F, K, MOVES, power_levels, uav, tx_power, actions, mask, safe, masked, flight,
         alive):
    """Mask the actions, move the UAVs, pay their energy (world_numpy's ``fly``)."""
    b_count, n, p = uav.shape[2], K[K_UAVS], K[K_LEVELS]
    move_of, level_of = np.empty(7 * p, dtype=np.int64), np.empty(7 * p, dtype=np.int64)
    for a in range(7 * p):  # tables, not two integer divisions per UAV and world
        move_of[a], level_of[a] = a // p, a % p
    for b in range(b_count):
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


@inline
def _move_users(F, K, users, waypoints, convoy_offset, keys, step_count):
    """Random waypoint, new waypoints on arrival; convoys (world_numpy's ``move_users``)."""
    b_count, c, speed = users.shape[2], K[K_PAIRS], F[F_SPEED]
    if speed <= 0:
        return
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
                counter = WAYPOINT_STREAM + np.uint64(step_count[b])
                for axis in range(2):
                    slot = np.uint64(u + axis * 2 * c)
                    waypoints[axis, u, b] = uniform_at(keys[b], counter, slot) * F[F_AREA]
    if K[K_CONVOY]:  # each D_n at its offset from S_n, clipped to the area
        for pair in range(c):
            for b in range(b_count):
                for axis in range(2):
                    value = users[axis, pair, b] + convoy_offset[axis, pair, b]
                    users[axis, c + pair, b] = min(max(value, 0.0), F[F_AREA])


@inline
def _move(F, K, MOVES, power_levels, uav, users, waypoints, convoy_offset, tx_power, keys,
          step_count, actions, mask):
    """
    Mask the actions and move the UAVs and the users.

    :return: ``(safe, masked, flight, alive)``: the applied actions and which of them were
        masked ``(B, N)``, P_fly ``(B,)``, and which UAVs were alive at the start ``(N, B)``.
    """
    b_count, n = uav.shape[2], K[K_UAVS]
    safe = np.empty((b_count, n), dtype=np.int64)
    masked = np.empty((b_count, n), dtype=np.bool_)
    flight = np.empty(b_count)
    alive = np.empty((n, b_count), dtype=np.bool_)  # at the start of the step
    _fly(F, K, MOVES, power_levels, uav, tx_power, actions, mask, safe, masked, flight, alive)
    _move_users(F, K, users, waypoints, convoy_offset, keys, step_count)
    return safe, masked, flight, alive


# ------------------------------------------------------------- observe, relay, reward
@jit
def _step_block(F, K, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive, flight,
                b0, w, scratch, out):
    """
    Observe, relay and reward worlds ``b0 .. b0 + w`` after their moves (``step``'s body).

    :param out: ``step``'s output arrays, in its return order (from ``obs`` to
        ``weighted``, without ``safe``, ``masked`` and ``flight``); rows ``b0 .. b0 + w``
        are written.
    """
    geometry, radio = scratch[0], scratch[3]
    d2, gains, jam = geometry[1], geometry[2], geometry[3]
    block_load, block_assignment, uav_rate, team, rates = \
        radio[1], radio[2], radio[8], radio[11], radio[12]
    n, c = K[K_UAVS], K[K_PAIRS]
    (obs, state, new_mask, jammer_d2, any_alive, truncated, global_reward, individual,
     global_terms, individual_terms, uplink, downlink, pair_rate, throughput, uav_throughput,
     assignment, load) = out[:17]
    observe_block(F, K, RULE, JAMMERS, uav, users, b0, w, scratch, obs, state, new_mask,
                  jammer_d2, any_alive)
    radio_block(F, K, gains, jam, tx_power, alive, -1, b0, w, radio)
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
        rewards(F, K, weights, d2, bb, b, relaying, flight, global_reward, global_terms,
                individual_terms, throughput, uav_throughput, load, out[17], out[18], out[19],
                out[20])
    if K[K_MARGINAL]:  # what the team would lose without UAV i
        for i in range(n):
            radio_block(F, K, gains, jam, tx_power, alive, i, b0, w, radio)
            for bb in range(w):
                individual_terms[b0 + bb, i, 0] = throughput[b0 + bb] - team[bb]
    for bb in range(w):
        individual_rewards(K, weights, b0 + bb, individual_terms, individual)


@inline
def _step_worlds(F, K, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
                 flight, wide, out):
    """
    ``_step_block`` for worlds ``wide ..`` one at a time, on per-world scratch.

    ``out`` and the scratch are unpacked once, before the loop: each array taken out of a
    tuple is a reference count, and per world those cost ~9 us of a 90 us step (B = 16).
    """
    b_count, n, c = uav.shape[2], K[K_UAVS], K[K_PAIRS]
    (obs, state, new_mask, jammer_d2, any_alive, truncated, global_reward, individual,
     global_terms, individual_terms, uplink, downlink, pair_rate, throughput, uav_throughput,
     assignment, load, collision, penalty, cooperation, weighted) = out
    scratch = world_scratch(K)
    d2, gains, jam = scratch[1], scratch[2], scratch[3]
    ul, dl, score = np.empty((n, c)), np.empty((n, c)), np.empty((n, c))
    ul_other, dl_heard, uav_rate = np.empty(n), np.empty(c), np.empty(n)
    scratch_load = np.empty(n, dtype=np.int64)
    scratch_assignment, scratch_rates = np.empty(c, dtype=np.int64), np.empty((3, c))
    for b in range(wide, b_count):
        any_alive[b] = observe_world(F, K, RULE, JAMMERS, uav, users, b, scratch, jammer_d2,
                                     obs, state, new_mask)
        truncated[b] = step_count[b] >= K[K_EPISODE_LENGTH] and any_alive[b]
        team = radio_world(F, K, gains, jam, tx_power, alive, -1, b, load[b], assignment[b],
                           ul, dl, score, ul_other, dl_heard, uplink[b], downlink[b],
                           pair_rate[b], uav_rate)
        throughput[b] = team
        relaying = 0
        for i in range(n):
            relaying += load[b, i] > 0
            uav_throughput[b, i] = uav_rate[i] / 1e6
        rewards(F, K, weights, d2, 0, b, relaying, flight, global_reward, global_terms,
                individual_terms, throughput, uav_throughput, load, collision, penalty,
                cooperation, weighted)
        if K[K_MARGINAL]:  # what the team would lose without UAV i
            for i in range(n):
                individual_terms[b, i, 0] = team - radio_world(
                    F, K, gains, jam, tx_power, alive, i, b, scratch_load, scratch_assignment,
                    ul, dl, score, ul_other, dl_heard, scratch_rates[0], scratch_rates[1],
                    scratch_rates[2], uav_rate)
        individual_rewards(K, weights, b, individual_terms, individual)


@inline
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


@inline
def _finish(F, K, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive, flight,
            wide, out):
    """
    Step the worlds from ``wide`` on world by world (``step``'s tail after its blocks).

    :return: ``(jammer_distance, energy)`` ``(B, N)`` of every world (info's
        ``jammer_distance_m`` and ``energy_j``).
    """
    b_count, n = uav.shape[2], K[K_UAVS]
    jammer_d2 = out[3]
    if wide < b_count:  # world by world, inlined into its callers
        _step_worlds(F, K, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
                     flight, wide, out)
    jammer_distance, energy = np.empty((b_count, n)), np.empty((b_count, n))
    for b in range(b_count):  # info's jammer_distance_m and energy_j
        for i in range(n):
            jammer_distance[b, i] = math.sqrt(jammer_d2[b, i])
            energy[b, i] = uav[3, i, b]
    return jammer_distance, energy


@inline
def _ordered(out, safe, masked, flight, jammer_distance, energy):
    """Return ``step``'s outputs in its documented order."""
    return (out[:10] + (safe, masked) + out[10:20]
            + (flight, out[20], jammer_distance, energy))


# --------------------------------------------------------------------- entry points
@jit
def step(F, K, MOVES, RULE, JAMMERS, power_levels, weights, uav, users, waypoints,
         convoy_offset, tx_power, keys, step_count, actions, mask):
    """
    One step of every world, after ``RelayWorld.step``'s argument checks.

    :param weights: the reward weights in ``reward_terms.WEIGHT_NAMES`` order.
    :param step_count: ``(B,)`` the step counters, already advanced (as the numpy backend
        has them before moving the users).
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
        scratch = block_scratch(K, BLOCK)
        for b0 in range(0, wide, BLOCK):
            _step_block(F, K, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
                        flight, b0, BLOCK, scratch, out)
    jammer_distance, energy = _finish(F, K, RULE, JAMMERS, weights, uav, users, tx_power,
                                      step_count, alive, flight, wide, out)
    return _ordered(out, safe, masked, flight, jammer_distance, energy)


@jit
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


@jit
def step_blocks(F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
                flight, first, stop, out):
    """Step the full blocks of worlds ``first .. stop`` (multiples of BLOCK) into ``out``."""
    scratch = block_scratch(K, BLOCK)
    for b0 in range(first, stop, BLOCK):
        _step_block(F, K, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
                    flight, b0, BLOCK, scratch, out)


@jit
def step_finish(F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power, step_count, alive,
                flight, wide, out, safe, masked):
    """Step the worlds from ``wide`` on alone; return what ``step`` returns."""
    jammer_distance, energy = _finish(F, K, RULE, JAMMERS, weights, uav, users, tx_power,
                                      step_count, alive, flight, wide, out)
    return _ordered(out, safe, masked, flight, jammer_distance, energy)


@jit
def first_outside(actions, count):
    """Return the flat index of the first action outside ``[0, count)``, or -1 if none is."""
    flat = actions.reshape(-1)
    for j in range(flat.size):
        if flat[j] < 0 or flat[j] >= count:
            return j
    return -1
