"""
The world step compiled with numba: world.py's numpy arithmetic, written world by world.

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
``RelayWorld``) and loops over the B worlds outside, so world b's result never depends on
the others. Arguments are plain arrays (numba unboxes a tuple or a NamedTuple of many
fields far more slowly than a few arrays): the constants that ``RelayWorld.__init__`` works
out once are packed by ``pack_constants`` into the vectors ``F`` (floats) and ``K``
(integers), indexed by the names below, and three small tables. Compiled code is cached
beside this file (numba ``cache=True``; ``scripts/setup.sh`` compiles it once), so a process
only loads it.
"""

import math

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)

# F: the float constants.
(F_AREA, F_USER_TX, F_BANDWIDTH, F_NOISE, F_EXPONENT, F_MIN_D2, F_COLLISION, F_RISK,
 F_SPACING, F_SPEED, F_FAIR, F_MAX_EXTRA, F_CLEARANCE) = range(13)
# K: the integer (and boolean) constants.
(K_UAVS, K_PAIRS, K_LEVELS, K_OBS_USERS, K_OBS_UAVS, K_ORDER_BY_INDEX, K_EXTENDED,
 K_CAPACITY, K_MAX_PAIRS, K_MARGINAL, K_CONVOY, K_MASK, K_LOW_USERS, K_LOW_UAVS,
 K_EPISODE_LENGTH, K_OBS_DIM, K_STATE_DIM, K_OBS_PAIRS, K_LOW_PAIRS) = range(19)
# MOVES (7, 5): per move, its dx, dy, dz, extra energy and energy cost (hover + extra).
# RULE (6, 7): per move but Stay, safety.MoveRule's bound axis, bound sign, bound step,
# bound limit, move axis, offset factor (-2 v) and v^2.
# JAMMERS (J, 4): x, y, z and power of each jammer.

_WAYPOINT_STREAM = np.uint64(1 << 32)  # counter_rng stream of the waypoint draws (world.py)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


def pack_constants(world):
    """Return ``(F, K, MOVES, RULE, JAMMERS)`` of a RelayWorld (from its numpy constants)."""
    from uav_relay_sim.world import _packing
    c, rule = world.config, world._move_rule
    f = np.zeros(13)
    f[[F_AREA, F_USER_TX, F_BANDWIDTH, F_NOISE, F_EXPONENT, F_MIN_D2, F_COLLISION, F_RISK,
       F_SPACING, F_SPEED, F_FAIR, F_MAX_EXTRA, F_CLEARANCE]] = [
        c.area_size_m, c.user_tx_power_w, c.bandwidth_hz, c.noise_power_w,
        -0.5 * c.path_loss_exponent, c.min_link_distance_m * c.min_link_distance_m,
        c.collision_distance_m, c.risk_distance_m, c.ideal_spacing_m,
        c.user_speed_m_per_step, world._fair_share, world._max_extra,
        rule._clearance_squared]
    i = np.zeros(19, dtype=np.int64)
    i[[K_UAVS, K_PAIRS, K_LEVELS, K_OBS_USERS, K_OBS_UAVS, K_ORDER_BY_INDEX, K_EXTENDED,
       K_CAPACITY, K_MAX_PAIRS, K_MARGINAL, K_CONVOY, K_MASK, K_LOW_USERS, K_LOW_UAVS,
       K_EPISODE_LENGTH, K_OBS_DIM, K_STATE_DIM, K_OBS_PAIRS, K_LOW_PAIRS]] = [
        world.num_uavs, world.num_pairs, world.num_power_levels, c.obs_num_users,
        c.obs_uavs, c.obs_order == 'index', c.obs_mode == 'extended',
        c.max_pairs_per_uav < world.num_pairs, c.max_pairs_per_uav, c.credit == 'marginal',
        world._convoy, bool(c.safety_mask), _packing(2 * world.num_pairs)[0],
        _packing(world.num_uavs)[0], c.episode_length, world.obs_dim, world.state_dim,
        c.obs_mode == 'pairs', _packing(world.num_pairs)[0]]
    moves = np.column_stack((world.moves, world._extra_energy, world._move_cost))
    table = np.column_stack((rule._bound_axis, rule._bound_sign.reshape(-1),
                             rule._bound_step.reshape(-1), rule._bound_limit.reshape(-1),
                             rule._move_axis, rule._offset_factor.reshape(-1),
                             rule._move_squared.reshape(-1)))
    jammers = np.column_stack((world.jammers, world._jammer_power.reshape(-1)))
    return (f, i, np.ascontiguousarray(moves, dtype=np.float64),
            np.ascontiguousarray(table, dtype=np.float64),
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


# -------------------------------------------------------------------- observing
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
    n, c, p = K[K_UAVS], K[K_PAIRS], K[K_LEVELS]
    nu = 2 * c
    nk = K[K_OBS_USERS]
    min_d2, exponent = F[F_MIN_D2], F[F_EXPONENT]
    for i in range(n):  # UAV i to every node: the 2C users, then the UAVs (self: infinity)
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
    for node in range(c, nu + n):  # jamming at the destinations and UAVs, jammer by jammer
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
    any_alive = False
    for i in range(n):  # the safety mask: safety.MoveRule, each of the 6 moves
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
    for i in range(n):  # o_i: own state, the K nearest users (or those K in index order)
        for f in range(5):
            obs[b, i, f] = uav[f, i, b]
        if K[K_OBS_PAIRS]:
            _observe_pairs(K, i, b, offsets, gain, obs, row, keys)
            _observe_uavs(K, i, b, offsets, d2, obs, row, keys)
            continue
        for u in range(nu):
            row[u] = d2[i, u]
        _nearest(row, keys, nu, K[K_LOW_USERS])
        order = keys[:nk]
        if K[K_ORDER_BY_INDEX]:
            _sort_small(order, nk)
        for slot in range(nk):
            user = order[slot]
            for axis in range(3):
                obs[b, i, 5 + 4 * slot + axis] = offsets[i, user, axis]
            obs[b, i, 8 + 4 * slot] = 10.0 * math.log10(gain[i, user])
        if K[K_EXTENDED]:
            start = 5 + 4 * nk
            for slot in range(nk):  # each user's role and its partner's offset
                user = order[slot]
                partner = user + c if user < c else user - c
                obs[b, i, start + 4 * slot] = 1.0 if user < c else -1.0
                for axis in range(3):
                    obs[b, i, start + 4 * slot + 1 + axis] = offsets[i, partner, axis]
            _observe_uavs(K, i, b, offsets, d2, obs, row, keys)
    for i in range(n):  # s: positions, then energies, then tau_stay, then the users
        for axis in range(3):
            state[b, 3 * i + axis] = uav[axis, i, b]
        state[b, 3 * n + i] = uav[3, i, b]
        state[b, 4 * n + i] = uav[4, i, b]
    for u in range(nu):
        for axis in range(3):
            state[b, 5 * n + 3 * u + axis] = users[axis, u, b]
    return any_alive


@_jit
def _observe_pairs(K, i, b, offsets, gain, obs, row, keys):
    """UAV i's entries of the 'pairs' o_i, nearest midpoint first (world._pair_observation)."""
    c = K[K_PAIRS]
    for pair in range(c):
        mx = 0.5 * (offsets[i, pair, 0] + offsets[i, c + pair, 0])
        my = 0.5 * (offsets[i, pair, 1] + offsets[i, c + pair, 1])
        row[pair] = np.sqrt(mx * mx + my * my)
    _nearest(row, keys, c, K[K_LOW_PAIRS])
    for slot in range(c):
        pair = keys[slot]
        at = 5 + 12 * slot
        for axis in range(3):
            source, destination = offsets[i, pair, axis], offsets[i, c + pair, axis]
            obs[b, i, at + axis] = 0.5 * (source + destination)
            obs[b, i, at + 4 + axis] = source
            obs[b, i, at + 7 + axis] = destination
        mx = 0.5 * (offsets[i, pair, 0] + offsets[i, c + pair, 0])
        my = 0.5 * (offsets[i, pair, 1] + offsets[i, c + pair, 1])
        obs[b, i, at + 3] = np.sqrt(mx * mx + my * my)
        obs[b, i, at + 10] = 10.0 * math.log10(gain[i, pair])
        obs[b, i, at + 11] = 10.0 * math.log10(gain[i, c + pair])


@_jit
def _observe_uavs(K, i, b, offsets, d2, obs, row, keys):
    """Fill the last 3 M numbers of UAV i's o_i: the offsets of the M nearest other UAVs."""
    n, nu, m = K[K_UAVS], 2 * K[K_PAIRS], K[K_OBS_UAVS]
    if m == 0:
        return
    start = K[K_OBS_DIM] - 3 * m
    for other in range(n):
        row[other] = d2[i, nu + other]
    _nearest(row, keys, n, K[K_LOW_UAVS])
    for slot in range(m):
        for axis in range(3):
            obs[b, i, start + 3 * slot + axis] = offsets[i, nu + keys[slot], axis]


@_jit
def _scratch(K):
    """Per-world scratch arrays of ``_observe_world``."""
    n, nodes = K[K_UAVS], 2 * K[K_PAIRS] + K[K_UAVS]
    return (np.empty((n, nodes, 3)), np.empty((n, nodes)), np.empty((n, 2 * K[K_PAIRS])),
            np.empty(K[K_PAIRS] + n), np.empty(nodes), np.empty(nodes, dtype=np.int64))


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
    offsets, d2, gain, jam, row, keys = _scratch(K)
    for b in range(b_count):
        any_alive[b] = _observe_world(F, K, MOVES, RULE, JAMMERS, uav, users, b, offsets, d2,
                                      gain, jam, jammer_d2, obs, state, mask, row, keys)
    return obs, state, mask, jammer_d2, any_alive


# -------------------------------------------------------------------------- radio
@_jit
def _radio(F, K, gain, jam, tx_power, alive, without, b, load, assignment, ul, dl, score,
           ul_other, dl_heard, uplink, downlink, pair_rate, uav_rate):
    """
    Association and rates of world b (world.py's ``_radio``), UAV ``without`` silent.

    :param alive: ``(N, B)`` who may relay; ``without`` a UAV to treat as not alive
        (marginal credit), or -1. Writes the per-world rows given and returns the team
        throughput in Mbit/s.
    """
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
        up = share * math.log2(1.0 + ul[relay, pair]
                               / (F[F_NOISE] + max(interference_up, 0.0)))
        down = share * math.log2(1.0 + dl[relay, pair]
                                 / (F[F_NOISE] + max(interference_down, 0.0)))
        uplink[pair], downlink[pair] = up, down
        rate = min(up, down)
        pair_rate[pair] = rate
        throughput += rate
        uav_rate[relay] += rate
    return throughput / 1e6


# --------------------------------------------------------------------------- step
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
        assignment, load, collision, collision_penalty, cooperation, flight_penalty)``,
        batch-first. Updates the state arrays in place.
    """
    b_count, n, c, p = uav.shape[2], K[K_UAVS], K[K_PAIRS], K[K_LEVELS]
    safe = np.empty((b_count, n), dtype=np.int64)
    masked = np.empty((b_count, n), dtype=np.bool_)
    flight = np.empty(b_count)
    alive = np.empty((n, b_count), dtype=np.bool_)  # at the start of the step
    for b in range(b_count):  # the safety mask, the moves, their energy (world.py's _fly)
        extra = 0.0
        for i in range(n):
            alive[i, b] = uav[3, i, b] > 0
            a = actions[b, i]
            allowed = mask[b, i, a]
            action = a if allowed else a % p
            safe[b, i], masked[b, i] = action, not allowed
            move, level = action // p, action % p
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
    offsets, d2, gain, jam, row, order = _scratch(K)
    ul, dl, score = np.empty((n, c)), np.empty((n, c)), np.empty((n, c))
    ul_other, dl_heard, uav_rate = np.empty(n), np.empty(c), np.empty(n)
    scratch_load, scratch_assignment = np.empty(n, dtype=np.int64), np.empty(c, dtype=np.int64)
    scratch_up, scratch_down, scratch_rate = np.empty(c), np.empty(c), np.empty(c)
    risk_range = F[F_RISK] - F[F_COLLISION]
    users_at = 2 * c
    for b in range(b_count):
        any_alive[b] = _observe_world(F, K, MOVES, RULE, JAMMERS, uav, users, b, offsets, d2,
                                      gain, jam, jammer_d2, obs, state, new_mask, row, order)
        truncated[b] = step_count[b] >= K[K_EPISODE_LENGTH] and any_alive[b]
        team = _radio(F, K, gain, jam, tx_power, alive, -1, b, load[b], assignment[b], ul,
                      dl, score, ul_other, dl_heard, uplink[b], downlink[b], pair_rate[b],
                      uav_rate)
        throughput[b] = team
        relaying = 0
        for i in range(n):
            relaying += load[b, i] > 0
            uav_throughput[b, i] = uav_rate[i] / 1e6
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
        collision[b], penalty[b], cooperation[b], flight_penalty = hit, risk_sum, coop, flight[b]
        global_terms[b, 0], global_terms[b, 1] = team, coop
        global_terms[b, 2], global_terms[b, 3] = risk_sum, flight_penalty
        # reward_terms.weighted_rewards, the one formula of R_t and r_i, for one world.
        global_reward[b] = (weights[0] * team + weights[1] * coop - weights[2] * risk_sum
                            - weights[3] * flight_penalty)
        for i in range(n):
            if K[K_MARGINAL]:  # what the team would lose without UAV i
                credit = team - _radio(F, K, gain, jam, tx_power, alive, i, b, scratch_load,
                                       scratch_assignment, ul, dl, score, ul_other,
                                       dl_heard, scratch_up, scratch_down, scratch_rate,
                                       uav_rate)
            else:
                credit = uav_throughput[b, i]
            bonus = min(load[b, i], F[F_FAIR]) / F[F_FAIR]
            individual_terms[b, i, 0], individual_terms[b, i, 1] = credit, bonus
            individual_terms[b, i, 2] = risk_sum
            individual[b, i] = weights[4] * credit + weights[5] * bonus - weights[6] * risk_sum
    return (obs, state, new_mask, jammer_d2, any_alive, truncated, global_reward, individual,
            global_terms, individual_terms, safe, masked, uplink, downlink, pair_rate,
            throughput, uav_throughput, assignment, load, collision, penalty, cooperation,
            flight)


def warm():
    """Compile every kernel (or load numba's cache) by stepping a small world once."""
    from uav_common.world_config import WorldConfig
    from uav_relay_sim.world import RelayWorld
    world = RelayWorld(WorldConfig(credit='marginal', obs_mode='extended',
                                   user_mobility='convoy'), 2, kernel='numba')
    world.reset(0)
    world.step(np.zeros((2, world.num_uavs), dtype=np.int64))


if __name__ == '__main__':  # scripts/setup.sh: compile once, so no mission waits for it
    warm()
