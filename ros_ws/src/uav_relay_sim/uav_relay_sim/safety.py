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


class MoveRule:
    """
    The move rule above, with its per-move constants worked out once.

    The world keeps one and calls it every step, handing it the UAV-UAV geometry it has
    computed anyway (or ``allowed_moves`` computes that geometry itself).
    """

    def __init__(self, moves, area_size, altitude_min, altitude_max, collision_distance,
                 enabled=True):
        """Take what does not change from step to step (``moves`` from ``move_vectors``)."""
        tolerance = 1e-9
        step = np.abs(moves).max(axis=0)  # (3,): the move length along each axis
        # Bounds: north, south, east, west, up, down test y, y, x, x, z, z. A step down
        # (p - s >= low - tol) is tested negated, s - p <= -(low - tol): negation is exact,
        # so one comparison per move gives the same booleans as the two-sided form.
        self._bound_axis = np.array([1, 1, 0, 0, 2, 2])
        self._bound_sign = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])[:, None, None]
        self._bound_step = step[self._bound_axis][:, None, None]
        self._bound_limit = np.array([
            area_size + tolerance, -(0.0 - tolerance), area_size + tolerance,
            -(0.0 - tolerance), altitude_max + tolerance, -(altitude_min - tolerance),
        ])[:, None, None]
        self._enabled = enabled
        # Collision: after move m (along axis a by v),
        # |p_i + m - p_j|^2 = d_ij^2 + v^2 + 2 v (p_i - p_j)_a, for each of the 6 moves at once.
        axis = [int(np.flatnonzero(move)[0]) for move in moves[1:]]
        value = np.array([move[a] for move, a in zip(moves[1:], axis)])
        self._move_axis = np.array(axis)
        # The offsets handed in are p_j - p_i: -2v times them is 2v (p_i - p_j), exactly.
        self._offset_factor = (-2.0 * value)[:, None, None, None]
        self._move_squared = (value ** 2)[:, None, None, None]
        self._clearance_squared = (collision_distance + np.abs(moves).max()) ** 2

    def allowed_moves(self, positions, alive, offsets=None, squared=None):
        """
        Return which of the 6 moves (all but Stay, which is always allowed) each UAV may take.

        :param positions: UAV positions ``(3, N, B)`` in m.
        :param alive: ``(N, B)`` bool, False for a UAV whose battery is empty.
        :param offsets: ``(3, N, N, B)`` p_j - p_i, computed here when not given.
        :param squared: ``(N, N, B)`` squared distances |p_i - p_j|^2 with infinity on the
            diagonal, computed here when not given.
        :return: ``(6, N, B)`` bool, True where allowed.
        """
        allowed = positions[self._bound_axis] * self._bound_sign
        allowed += self._bound_step
        allowed = allowed <= self._bound_limit
        n = positions.shape[1]
        if self._enabled and n > 1:
            if offsets is None:
                offsets = positions[:, None, :, :] - positions[:, :, None, :]
                squared = offsets[0] * offsets[0] + offsets[1] * offsets[1]
                squared += offsets[2] * offsets[2]
                squared[np.arange(n), np.arange(n)] = np.inf
            moved = offsets[self._move_axis]  # (6, N, N, B)
            moved *= self._offset_factor
            moved += squared + self._move_squared
            allowed &= moved.min(axis=2) >= self._clearance_squared
        allowed &= alive
        return allowed

    def table(self):
        """
        Return the rule as one ``(6, 7)`` float table, and the squared clearance.

        Per move but Stay: its bound axis, bound sign, bound step, bound limit, move axis,
        offset factor (-2 v) and v^2 (what the compiled world step reads).
        """
        table = np.column_stack((self._bound_axis, self._bound_sign.reshape(-1),
                                 self._bound_step.reshape(-1), self._bound_limit.reshape(-1),
                                 self._move_axis, self._offset_factor.reshape(-1),
                                 self._move_squared.reshape(-1)))
        return np.ascontiguousarray(table, dtype=np.float64), self._clearance_squared


def apply_mask(actions, mask, num_power_levels, row_offsets=None):
    """
    Replace every masked action by Stay at the chosen power level.

    :param actions: ``(B, N)`` integer actions.
    :param mask: ``(B, N, A)`` bool action mask (C-contiguous).
    :param row_offsets: ``(B, N)`` ``b * N * A + i * A`` if precomputed (the world does).
    :return: ``(safe_actions, overridden)``: the actions applied and a ``(B, N)`` bool of
        where the mask changed them.
    """
    if row_offsets is None:
        row_offsets = np.arange(actions.size).reshape(actions.shape) * mask.shape[-1]
    allowed = mask.reshape(-1)[row_offsets + actions]
    safe = np.where(allowed, actions, actions % num_power_levels)
    return safe, ~allowed
