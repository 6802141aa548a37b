"""
What every policy is called with and what its moves mean.

The contract between the world, the heuristics (``uav_agent.baselines``), the learned actors
and the planner reference (``uav_agent.planner``).
"""

from typing import NamedTuple

import numpy as np


def move_vectors(move_step, climb_step):
    """Return the 7 move displacements ``(7, 3)`` in m: stay, N, S, E, W, up, down."""
    return np.array([[0, 0, 0], [0, move_step, 0], [0, -move_step, 0], [move_step, 0, 0],
                     [-move_step, 0, 0], [0, 0, climb_step], [0, 0, -climb_step]], float)


class PolicyView(NamedTuple):
    """What a policy is called with; each policy documents which parts it reads."""

    observations: np.ndarray
    """``(B, N, obs_dim)`` local observations (all a CTDE actor may read)."""
    action_mask: np.ndarray
    """``(B, N, num_actions)`` bool safety mask."""
    snapshot: dict
    """``RelayWorld.snapshot()``: global positions (for heuristic baselines)."""
    world: object = None
    """The RelayWorld itself: only the planner reference reads it (its model)."""
