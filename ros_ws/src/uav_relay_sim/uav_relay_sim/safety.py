"""
The safety mask that every policy's actions go through (the paper's baselines section).

Rule: a move is allowed only if it keeps the UAV inside the area and the altitude band and
ends at least ``collision_distance + max_step`` from the *current* position of every other
UAV, where max_step is the longest single move. Since the other UAV moves at most max_step
in the same step, no two UAVs can then end a step closer than the collision distance.
Stay is always allowed (at any power); a UAV with an empty battery may only stay. A masked
action is replaced by Stay at the power level the policy chose.
"""

import numpy as np


def move_vectors(move_step, climb_step):
    """Return the 7 move displacements ``(7, 3)`` in m: stay, N, S, E, W, up, down."""
    return np.array([[0, 0, 0], [0, move_step, 0], [0, -move_step, 0], [move_step, 0, 0],
                     [-move_step, 0, 0], [0, 0, climb_step], [0, 0, -climb_step]], float)


def move_mask(positions, alive, moves, area_size, altitude_min, altitude_max,
              collision_distance, enabled=True):
    """
    Return which of the 7 moves each UAV may take, for every world.

    Arrays are batch-last, as the world holds them, so numpy's inner loops run over worlds.

    :param positions: UAV positions ``(3, N, B)`` in m.
    :param alive: ``(N, B)`` bool, False for a UAV whose battery is empty.
    :param moves: move displacements ``(7, 3)`` from ``move_vectors``: stay first, then
        moves along one axis each.
    :param enabled: False keeps only the area/altitude bounds (no collision rule).
    :return: ``(7, N, B)`` bool, True where allowed.
    """
    tolerance = 1e-9
    x, y, z = positions
    step = np.abs(moves).max(axis=0)  # (3,): the move length along each axis
    allowed = np.empty((7,) + positions.shape[1:], dtype=bool)
    allowed[0] = True
    allowed[1] = y + step[1] <= area_size + tolerance
    allowed[2] = y - step[1] >= -tolerance
    allowed[3] = x + step[0] <= area_size + tolerance
    allowed[4] = x - step[0] >= -tolerance
    allowed[5] = z + step[2] <= altitude_max + tolerance
    allowed[6] = z - step[2] >= altitude_min - tolerance
    n = positions.shape[1]
    if enabled and n > 1:
        clearance = collision_distance + np.abs(moves).max()
        # After move m (along axis a by v): |p_i + m - p_j|^2 = d_ij^2 + v^2 + 2 v (p_i - p_j)_a.
        diff = positions[:, :, None, :] - positions[:, None, :, :]  # (3, N, N, B)
        d2 = diff[0] * diff[0] + diff[1] * diff[1] + diff[2] * diff[2]
        d2[np.arange(n), np.arange(n)] = np.inf
        moved = np.empty((6,) + d2.shape)
        for index, move in enumerate(moves[1:]):
            axis = int(np.flatnonzero(move)[0])
            np.multiply(diff[axis], 2.0 * move[axis], out=moved[index])
            moved[index] += d2 + move[axis] ** 2
        allowed[1:] &= moved.min(axis=2) >= clearance ** 2
    allowed[1:] &= alive
    allowed[0] = True
    return allowed


def action_mask(move_allowed, num_power_levels):
    """Expand a batch-last move mask ``(7, N, B)`` to the action mask ``(B, N, 7 * P)``."""
    return np.repeat(move_allowed.transpose(2, 1, 0), num_power_levels, axis=-1)


def apply_mask(actions, mask, num_power_levels):
    """
    Replace every masked action by Stay at the chosen power level.

    :param actions: ``(B, N)`` integer actions.
    :param mask: ``(B, N, A)`` bool action mask.
    :return: ``(safe_actions, overridden)``: the actions applied and a ``(B, N)`` bool of
        where the mask changed them.
    """
    flat = np.arange(actions.size).reshape(actions.shape) * mask.shape[-1] + actions
    allowed = mask.reshape(-1)[flat]
    safe = np.where(allowed, actions, actions % num_power_levels)
    return safe, ~allowed
