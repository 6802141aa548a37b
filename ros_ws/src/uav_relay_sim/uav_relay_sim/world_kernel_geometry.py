"""
The compiled world's geometry: offsets, squared distances, gains, jamming, the safety mask.

Each part comes twice: for one world (``*_world``, world b of the batch-last state arrays)
and for a block of ``w`` worlds (world index innermost in the block's scratch, so that the
compiler runs the loops over worlds as SIMD). Both call the same scalar formulas
(``world_kernel_base``), so that world b gets the same bits either way.
"""

import numpy as np
from uav_relay_sim.world_kernel_base import (F_CLEARANCE, F_EXPONENT, F_MIN_D2, gain, inline,
                                             jammed, jit, K_LEVELS, K_MASK, K_PAIRS, K_UAVS,
                                             moved_squared, within_bounds)


# ---------------------------------------------------------------------- one world
@inline
def geometry_world(F, K, uav, users, b, offsets, d2, gains):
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
            offsets[i, node, 0, 0] = ox
            offsets[i, node, 1, 0] = oy
            offsets[i, node, 2, 0] = oz
            squared = ox * ox + oy * oy + oz * oz
            if node == nu + i:
                squared = np.inf
            d2[i, node, 0] = squared
            if node < nu:  # the UAV-UAV gains are never used
                gains[i, node, 0] = gain(squared, min_d2, exponent)


@inline
def jamming_world(F, K, JAMMERS, uav, users, b, jam, jammer_d2):
    """Jamming at world b's destinations and UAVs, jammer by jammer; the nearest jammer."""
    n, c = K[K_UAVS], K[K_PAIRS]
    nu = 2 * c
    min_d2, exponent = F[F_MIN_D2], F[F_EXPONENT]
    for node in range(c, nu + n):
        if node < nu:
            x, y, z = users[0, node, b], users[1, node, b], users[2, node, b]
        else:
            x, y, z = uav[0, node - nu, b], uav[1, node - nu, b], uav[2, node - nu, b]
        total, closest = 0.0, np.inf
        for j in range(JAMMERS.shape[0]):
            jammer = (JAMMERS[j, 0], JAMMERS[j, 1], JAMMERS[j, 2], JAMMERS[j, 3])
            received, squared = jammed(jammer, x, y, z, min_d2, exponent)
            total = received if j == 0 else total + received
            closest = min(closest, squared)
        jam[node - c] = total
        if node >= nu:
            jammer_d2[b, node - nu] = closest


@inline
def mask_world(F, K, RULE, uav, b, offsets, d2, mask):
    """World b's safety mask (safety.MoveRule, each of the 6 moves); whether any UAV lives."""
    n, p, nu = K[K_UAVS], K[K_LEVELS], 2 * K[K_PAIRS]
    any_alive = False
    for i in range(n):
        alive = uav[3, i, b] > 0
        any_alive = any_alive or alive
        for a in range(p):
            mask[b, i, a] = True  # Stay, at any power
        for move in range(6):
            bound = (RULE[move, 1], RULE[move, 2], RULE[move, 3])
            allowed = within_bounds(bound, uav[int(RULE[move, 0]), i, b])
            if allowed and K[K_MASK] and n > 1:
                along, factor, v2 = int(RULE[move, 4]), RULE[move, 5], RULE[move, 6]
                closest = np.inf
                for other in range(n):
                    closest = min(closest, moved_squared(
                        factor, v2, offsets[i, nu + other, along, 0], d2[i, nu + other, 0]))
                allowed = closest >= F[F_CLEARANCE]
            allowed = allowed and alive
            for a in range(p):
                mask[b, i, (move + 1) * p + a] = allowed
    return any_alive


# ---------------------------------------------------------------- a block of worlds
@inline
def _gain_row(d2, out, w, min_d2, exponent):
    """``out[:w] = gain(d2[:w])``, the exponent's case chosen once for the row (SIMD)."""
    if exponent == -1.0:
        for bb in range(w):
            out[bb] = gain(d2[bb], min_d2, -1.0)
    elif exponent == 1.0:
        for bb in range(w):
            out[bb] = gain(d2[bb], min_d2, 1.0)
    elif exponent == 2.0:
        for bb in range(w):
            out[bb] = gain(d2[bb], min_d2, 2.0)
    else:
        for bb in range(w):
            out[bb] = gain(d2[bb], min_d2, exponent)


@inline
def _jamming(F, JAMMERS, points, index, b0, w, total, closest):
    """Add up the jamming at node ``points[:, index]`` of worlds ``b0 .. b0 + w``."""
    min_d2, exponent = F[F_MIN_D2], F[F_EXPONENT]
    if JAMMERS.shape[0] == 0:
        for bb in range(w):
            total[bb] = 0.0
            closest[bb] = np.inf
    for j in range(JAMMERS.shape[0]):  # jammer by jammer, as the numpy backend adds them
        jammer = (JAMMERS[j, 0], JAMMERS[j, 1], JAMMERS[j, 2], JAMMERS[j, 3])
        for bb in range(w):
            b = b0 + bb
            received, squared = jammed(jammer, points[0, index, b], points[1, index, b],
                                       points[2, index, b], min_d2, exponent)
            if j == 0:
                total[bb] = received
                closest[bb] = min(np.inf, squared)
            else:
                total[bb] = total[bb] + received
                closest[bb] = min(closest[bb], squared)


@jit
def geometry_block(F, K, JAMMERS, uav, users, b0, w, geometry, jammer_d2):
    """Offsets, squared distances, user-link gains and jamming of worlds ``b0 .. b0 + w``."""
    offsets, d2, gains, jam, closest = geometry[:5]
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
            _gain_row(d2[i, node], gains[i, node], w, F[F_MIN_D2], F[F_EXPONENT])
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
        _jamming(F, JAMMERS, users, c + pair, b0, w, jam[pair], closest)
    for i in range(n):
        _jamming(F, JAMMERS, uav, i, b0, w, jam[c + i], closest)
        for bb in range(w):
            jammer_d2[b0 + bb, i] = closest[bb]


@jit
def mask_block(F, K, RULE, uav, b0, w, geometry, flags, mask, any_alive):
    """safety.MoveRule for each of the 6 moves of each UAV; ``any_alive`` of each world."""
    offsets, d2 = geometry[0], geometry[1]
    alive, allowed, closest = flags
    n, p, nu = K[K_UAVS], K[K_LEVELS], 2 * K[K_PAIRS]
    check_spacing, clearance = K[K_MASK] != 0 and n > 1, F[F_CLEARANCE]
    for bb in range(w):
        any_alive[b0 + bb] = False
    for i in range(n):
        for bb in range(w):
            alive[bb] = uav[3, i, b0 + bb] > 0
            any_alive[b0 + bb] = any_alive[b0 + bb] | alive[bb]
            for a in range(p):
                mask[b0 + bb, i, a] = True  # Stay, at any power
        for move in range(6):
            axis = int(RULE[move, 0])
            bound = (RULE[move, 1], RULE[move, 2], RULE[move, 3])
            for bb in range(w):
                allowed[bb] = within_bounds(bound, uav[axis, i, b0 + bb])
            if check_spacing:
                along, factor, v2 = int(RULE[move, 4]), RULE[move, 5], RULE[move, 6]
                for bb in range(w):
                    closest[bb] = np.inf
                for other in range(n):
                    for bb in range(w):
                        closest[bb] = min(closest[bb], moved_squared(
                            factor, v2, offsets[i, nu + other, along, bb], d2[i, nu + other, bb]))
                for bb in range(w):
                    allowed[bb] = allowed[bb] & (closest[bb] >= clearance)
            for bb in range(w):
                ok = allowed[bb] & alive[bb]
                for a in range(p):
                    mask[b0 + bb, i, (move + 1) * p + a] = ok
