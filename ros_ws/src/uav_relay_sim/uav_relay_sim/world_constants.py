"""
What the world works out once from its WorldConfig: the constants both backends read.

The numpy backend (``uav_relay_sim.world_numpy``) and the compiled step
(``uav_relay_sim.world_kernel``, which packs them into its vectors) read the same
``WorldConstants``, built once per world, and the same ``ObservationLayout``
(``uav_common.world_layout``); neither backend imports the other.
"""

import dataclasses
import functools
import math

import numpy as np
from uav_common.policy_interface import move_vectors
from uav_common.world_layout import ObservationLayout
from uav_relay_sim.safety import MoveRule


@functools.lru_cache(maxsize=None)
def packing(count):
    """Index mask, value mask and indices for packing ``count`` indices into float bits."""
    bits = max(1, (count - 1).bit_length())
    low = np.int64((1 << bits) - 1)
    return low, ~low, np.arange(count, dtype=np.int64)


@dataclasses.dataclass(frozen=True, eq=False)
class WorldConstants:
    """The constants of a world, independent of the batch size (treat the arrays as read-only)."""

    config: object
    """The WorldConfig they come from."""
    layout: ObservationLayout
    """Where each number of o_i and s sits."""
    moves: np.ndarray
    """``(7, 3)`` the displacement of each move (Stay first), in m."""
    power_levels: np.ndarray
    """``(P,)`` the UAV transmit power levels, in W."""
    jammers: np.ndarray
    """``(J, 3)`` jammer positions, in m."""
    jammer_power: np.ndarray
    """``(J, 1, 1)`` each jammer's power, in W (broadcast over nodes and worlds)."""
    extra_energy: np.ndarray
    """``(7,)`` the move or climb energy of each move over a step, in J."""
    hover_energy: float
    """Hover energy of a step, in J."""
    move_cost: np.ndarray
    """``(7,)`` hover plus move energy of each move, the same sum a step does, in J."""
    max_extra: float
    """The largest extra energy of a move (P_fly's scale), at least 1e-12 J."""
    move_rule: MoveRule
    """The safety mask's rule (``uav_relay_sim.safety``)."""
    fair_share: int
    """ceil(N_C / N_U), B_assign's scale."""
    convoy: bool
    """Whether destinations ride with their sources (``user_mobility: convoy``)."""
    partner: np.ndarray
    """``(2 N_C,)`` each ground user's partner (S_n <-> D_n)."""

    @classmethod
    def from_config(cls, config):
        """Work the constants out from a WorldConfig."""
        c = config
        moves = move_vectors(c.move_step_m, c.climb_step_m)
        extra = np.array([0.0, 1, 1, 1, 1, 0, 0]) * c.move_power_w
        extra[5] = c.climb_power_w
        extra_energy = extra * c.step_duration_s
        hover_energy = c.hover_power_w * c.step_duration_s
        jammers = np.asarray(c.jammer_positions_m, dtype=float).reshape(-1, 3)
        return cls(
            config=c, layout=c.layout, moves=moves,
            power_levels=np.asarray(c.power_levels_w, dtype=float), jammers=jammers,
            jammer_power=np.broadcast_to(np.asarray(c.jammer_power_w, dtype=float),
                                         (len(jammers),))[:, None, None].copy(),
            extra_energy=extra_energy, hover_energy=hover_energy,
            move_cost=hover_energy + extra_energy,
            max_extra=max(float(extra.max()) * c.step_duration_s, 1e-12),
            move_rule=MoveRule(moves, c.area_size_m, c.altitude_min_m, c.altitude_max_m,
                               c.collision_distance_m, c.safety_mask),
            fair_share=math.ceil(c.num_pairs / c.num_uavs),
            convoy=c.user_mobility == 'convoy',
            partner=np.concatenate((np.arange(c.num_pairs) + c.num_pairs,
                                    np.arange(c.num_pairs))))
