"""
The paper's heuristic baselines as pure, batched policies, registered by name.

Every policy is called with a ``PolicyView`` (``uav_common.policy_interface``) and returns
``(B, N_U)`` integer actions; the world then applies the
same safety mask to them as to a learned policy's (the paper's fair-comparison rule). What
each policy reads (none of them is a CTDE actor, so they may read global positions):

* ``random``: nothing; a uniform draw from the 21 actions.
* ``safe_greedy``: its own position, every ground pair's positions (to pick the pair whose
  S-D midpoint is closest) and the positions of UAVs within ``repulsion_radius_m``; flies
  toward that midpoint at the lowest altitude, pushed away from nearby UAVs, at max power.
* ``spacing_coop``: as safe_greedy, but the repulsion is a tanh spacing term over the UAVs
  within twice the ideal inter-UAV distance (``ideal_spacing_m`` of the world) that pushes
  each pair toward that distance.
* ``safe_greedy_p1``, ``spacing_coop_p1``: the same moves at the lowest power (0.05 W).
* ``fixed_pair``: as safe_greedy, but UAV i always flies toward pair i's midpoint (pair
  i mod C): a division of the pairs fixed in advance, so the UAVs never chase the same
  pair, at the cost of not choosing the nearest. It reads the same positions as
  safe_greedy; the pairs' numbering is its only shared knowledge.

Moves are chosen by projecting the desired direction on the 7 moves; a move whose
projection is below ``stay_threshold`` loses to Stay, and moves the mask forbids are skipped.
"""

import numpy as np
from uav_common.baseline_config import BaselineConfig
from uav_common.policy_interface import move_vectors


class RandomPolicy:
    """Uniform over all actions (a lower bound); reads nothing."""

    def __init__(self, world_config, baseline_config, seed):
        """Draw from ``numpy.random.default_rng(seed)``."""
        self.num_actions = world_config.num_actions
        self.rng = np.random.default_rng(seed)

    def __call__(self, view):
        """Return ``(B, N)`` uniform actions (the mask is applied by the world)."""
        return self.rng.integers(0, self.num_actions, view.action_mask.shape[:2])


class GreedyRelayPolicy:
    """Safe-Greedy / Spacing-Coop: fly toward the closest pair's midpoint, keep apart."""

    def __init__(self, world_config, baseline_config, seed, spacing, low_power,
                 fixed_pair=False):
        """
        Configure one of the heuristic variants.

        :param spacing: use the tanh spacing term (Spacing-Coop) instead of repulsion.
        :param low_power: transmit at the lowest level (the ``_p1`` variants), else highest.
        :param fixed_pair: UAV i flies toward pair i mod C, not the closest pair.
        """
        self.world = world_config
        self.config = baseline_config
        self.spacing = spacing
        self.fixed_pair = fixed_pair
        self.power_level = 0 if low_power else len(world_config.power_levels_w) - 1
        moves = move_vectors(1.0, 1.0)
        self.directions = moves  # unit vectors (stay is zero)

    def __call__(self, view):
        """Return ``(B, N)`` actions from the snapshot's positions and the action mask."""
        snapshot, mask = view.snapshot, view.action_mask
        pos = snapshot['uav_positions']  # (B, N, 3)
        mid = 0.5 * (snapshot['source_positions'] + snapshot['destination_positions'])
        horizontal = pos[:, :, None, :2] - mid[:, None, :, :2]  # (B, N, C, 2)
        if self.fixed_pair:
            closest = np.broadcast_to(np.arange(pos.shape[1]) % mid.shape[1], pos.shape[:2])
        else:
            closest = (horizontal ** 2).sum(-1).argmin(axis=2)  # (B, N)
        target = np.take_along_axis(mid, closest[..., None], axis=1)  # (B, N, 3)
        target[..., 2] = self.world.altitude_min_m
        attraction = target - pos
        length = np.linalg.norm(attraction, axis=-1, keepdims=True)
        step = self.world.move_step_m
        attraction = np.where(length > 0.5 * step, attraction / np.maximum(length, 1e-9), 0.0)

        diff = pos[:, :, None, :] - pos[:, None, :, :]  # (B, N, N, 3): from j to i
        dist = np.linalg.norm(diff, axis=-1)
        n = pos.shape[1]
        dist[:, np.arange(n), np.arange(n)] = np.inf
        unit = diff / np.where(np.isfinite(dist), np.maximum(dist, 1e-9), 1.0)[..., None]
        if self.spacing:
            ideal = self.world.ideal_spacing_m
            strength = self.config.spacing_gain * np.tanh(
                (ideal - dist) / self.config.spacing_scale_m)
            # Push apart inside the ideal distance, pull gently up to twice it, ignore beyond.
            strength = np.where(dist < 2.0 * ideal, strength, 0.0)
        else:
            radius = self.config.repulsion_radius_m
            strength = np.where(dist < radius, self.config.repulsion_gain
                                * (radius / np.maximum(dist, 1e-9) - 1.0), 0.0)
        push = (strength[..., None] * unit).sum(axis=2)
        desired = attraction + push
        norm = np.linalg.norm(desired, axis=-1, keepdims=True)
        desired = desired / np.maximum(norm, 1e-9)

        score = desired @ self.directions.T  # (B, N, 7): cosine with each move
        score[..., 0] = self.config.stay_threshold
        num_power = len(self.world.power_levels_w)
        move_allowed = mask[..., ::num_power]  # (B, N, 7): the mask of each move
        score = np.where(move_allowed, score, -np.inf)
        move = score.argmax(axis=-1)
        return move * num_power + self.power_level


BASELINES = {
    'random': lambda w, b, s: RandomPolicy(w, b, s),
    'safe_greedy': lambda w, b, s: GreedyRelayPolicy(w, b, s, spacing=False, low_power=False),
    'spacing_coop': lambda w, b, s: GreedyRelayPolicy(w, b, s, spacing=True, low_power=False),
    'safe_greedy_p1': lambda w, b, s: GreedyRelayPolicy(w, b, s, spacing=False, low_power=True),
    'spacing_coop_p1': lambda w, b, s: GreedyRelayPolicy(w, b, s, spacing=True, low_power=True),
    'fixed_pair': lambda w, b, s: GreedyRelayPolicy(w, b, s, spacing=False, low_power=False,
                                                    fixed_pair=True),
}


def make_baseline(name, world_config, baseline_config=None, seed=0):
    """
    Return the baseline policy registered as ``name``.

    :param name: one of ``BASELINES``.
    :param world_config: the WorldConfig the policy flies in.
    :param baseline_config: a BaselineConfig (defaults if None).
    :param seed: seed of the policy's own randomness (only ``random`` has any).
    :raises ValueError: for an unknown name, listing the known ones.
    """
    if name not in BASELINES:
        raise ValueError(f'unknown baseline {name!r} (known: {", ".join(BASELINES)})')
    return BASELINES[name](world_config, baseline_config or BaselineConfig(), seed)
