"""
The compiled world's radio and rewards: association, interference, hop rates, reward terms.

The association and the rates come for one world (``radio_world``) and for a block of
worlds (``radio_block``); both apply the same argmax rule (``better_relay``) and rate
formula (``pair_rates``) of ``world_kernel_base``. The reward terms (``rewards``) are
written world by world from either path's geometry.
"""

import math

import numpy as np
from uav_relay_sim.world_kernel_base import (better_relay, F_BANDWIDTH, F_COLLISION, F_FAIR,
                                             F_NOISE, F_RISK, F_SPACING, F_USER_TX, inline, jit,
                                             K_CAPACITY, K_MAX_PAIRS, K_PAIRS, K_UAVS,
                                             pair_rates)


# ---------------------------------------------------------------------- one world
@jit
def radio_world(F, K, gains, jam, tx_power, alive, without, b, load, assignment, ul, dl,
                score, ul_other, dl_heard, uplink, downlink, pair_rate, uav_rate):
    """
    Association and rates of world b, UAV ``without`` silent.

    :param gains: the per-world scratch's ``(N, 2C, 1)`` user-link gains.
    :param alive: ``(N, B)`` who may relay; ``without`` a UAV to treat as not alive
        (marginal credit), or -1. Writes the per-world rows given and returns the team
        throughput in Mbit/s.
    """
    _associate_world(F, K, gains, tx_power, alive, without, b, load, assignment, ul, dl,
                     score)
    return _rates_world(F, K, jam, load, assignment, ul, dl, ul_other, dl_heard, uplink,
                        downlink, pair_rate, uav_rate)


@inline
def _associate_world(F, K, gains, tx_power, alive, without, b, load, assignment, ul, dl,
                     score):
    """World b's hop signals, and each pair's relay (pairs in index order); the loads."""
    n, c = K[K_UAVS], K[K_PAIRS]
    any_alive = False
    for i in range(n):
        relay = alive[i, b] and i != without
        any_alive = any_alive or relay
        load[i] = 0
        for pair in range(c):
            up = F[F_USER_TX] * gains[i, pair, 0]
            down = tx_power[i, b] * gains[i, c + pair, 0]
            ul[i, pair] = up
            dl[i, pair] = down
            score[i, pair] = min(up, down) if relay else -np.inf
    capacity, max_pairs = K[K_CAPACITY], K[K_MAX_PAIRS]
    for pair in range(c):  # pairs in index order; first best UAV (argmax) on ties
        best, value = -1, -np.inf
        for i in range(n):
            s = score[i, pair] if not capacity or load[i] < max_pairs else -np.inf
            best, value = better_relay(i, s, best, value)
        if (capacity and not np.isfinite(value)) or not (capacity or any_alive):
            best = -1
        assignment[pair] = best
        if best >= 0:
            load[best] += 1


@inline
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
            uplink[pair], downlink[pair], pair_rate[pair] = 0.0, 0.0, 0.0
            continue
        up, down, rate = pair_rates(F[F_BANDWIDTH], F[F_NOISE], load[relay], ul[relay, pair],
                                    ul_other[relay] + jam[c + relay], dl[relay, pair],
                                    dl_heard[pair] - dl[relay, pair] + jam[pair])
        uplink[pair], downlink[pair], pair_rate[pair] = up, down, rate
        throughput += rate
        uav_rate[relay] += rate
    return throughput / 1e6


# ---------------------------------------------------------------- a block of worlds
@jit
def radio_block(F, K, gains, jam, tx_power, alive, without, b0, w, radio):
    """
    Associate and rate worlds ``b0 .. b0 + w``, UAV ``without`` silent.

    :param alive: ``(N, B)`` who may relay; ``without`` a UAV to treat as not alive
        (marginal credit), or -1.
    :param radio: the block's scratch, written: ``(relay (N, w), load (N, w), assignment
        (C, w), ul, dl, score (N, C, w), ul_other (N, w), dl_heard (C, w), uav_rate (N, w),
        any_relay (w,), value (w,), throughput (w,): the team's in Mbit/s, rates (3, C, w):
        uplink, downlink and pair rate)``.
    """
    _associate(F, K, gains, tx_power, alive, without, b0, w, radio)
    _rates(F, K, jam, w, radio)


@inline
def _associate(F, K, gains, tx_power, alive, without, b0, w, radio):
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
                up = user_tx * gains[i, pair, bb]
                down = tx_power[i, b0 + bb] * gains[i, c + pair, bb]
                ul[i, pair, bb] = up
                dl[i, pair, bb] = down
                score[i, pair, bb] = min(up, down) if relay[i, bb] else -np.inf
    capacity, max_pairs = K[K_CAPACITY], K[K_MAX_PAIRS]
    for pair in range(c):  # pairs in index order; first best UAV (argmax) on ties
        for i in range(n):
            if capacity:
                for bb in range(w):
                    s = score[i, pair, bb] if load[i, bb] < max_pairs else -np.inf
                    assignment[pair, bb], value[bb] = better_relay(
                        i, s, assignment[pair, bb], value[bb])
            else:
                for bb in range(w):
                    assignment[pair, bb], value[bb] = better_relay(
                        i, score[i, pair, bb], assignment[pair, bb], value[bb])
        for bb in range(w):
            if (capacity and not np.isfinite(value[bb])) or not (capacity or any_relay[bb]):
                assignment[pair, bb] = -1
        for i in range(n):
            for bb in range(w):
                load[i, bb] += 1 if assignment[pair, bb] == i else 0


@inline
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
                rates[0, pair, bb], rates[1, pair, bb], rates[2, pair, bb] = 0.0, 0.0, 0.0
                continue
            up, down, rate = pair_rates(
                bandwidth, noise, load[best, bb], ul[best, pair, bb],
                ul_other[best, bb] + jam[c + best, bb], dl[best, pair, bb],
                dl_heard[pair, bb] - dl[best, pair, bb] + jam[pair, bb])
            rates[0, pair, bb], rates[1, pair, bb], rates[2, pair, bb] = up, down, rate
            throughput[bb] += rate
            uav_rate[best, bb] += rate
    for bb in range(w):
        throughput[bb] = throughput[bb] / 1e6


# -------------------------------------------------------------------------- rewards
@inline
def rewards(F, K, weights, d2, bb, b, relaying, flight, global_reward, global_terms,
            individual_terms, throughput, uav_throughput, load, collision, penalty,
            cooperation, weighted):
    """
    Write world b's P_col, collision, R_coop, global terms, R_t and individual terms.

    The credit term is the UAV's own throughput; marginal credit replaces it afterwards.

    :param d2: the ``(N, 2C + N, w)`` squared distances of a block (or one world's, w = 1),
        world b's in column ``bb``; ``relaying`` how many UAVs relay.
    """
    n, c = K[K_UAVS], K[K_PAIRS]
    users_at = 2 * c
    risk_range = F[F_RISK] - F[F_COLLISION]
    team = throughput[b]
    # P_col over UAV pairs i < j, any collision, the spacing part of R_coop.
    hit, risk_sum = False, 0.0
    for i in range(n):
        for j in range(i + 1, n):
            dist = math.sqrt(d2[i, users_at + j, bb])
            hit = hit or dist < F[F_COLLISION]
            risk_sum += min(max((F[F_RISK] - dist) / risk_range, 0.0), 1.0)
    spacing = 1.0
    if n > 1:
        spacing = 0.0
        for i in range(n):
            closest = np.inf
            for j in range(n):
                closest = min(closest, d2[i, users_at + j, bb])
            spacing += math.tanh(math.sqrt(closest) / F[F_SPACING])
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


@inline
def individual_rewards(K, weights, b, individual_terms, individual):
    """reward_terms.weighted_rewards' r_i of world b."""
    for i in range(K[K_UAVS]):
        individual[b, i] = (weights[4] * individual_terms[b, i, 0]
                            + weights[5] * individual_terms[b, i, 1]
                            - weights[6] * individual_terms[b, i, 2])
