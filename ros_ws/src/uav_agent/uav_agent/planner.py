"""
The planner: a centralized, model-based *reference* above the baselines, not a baseline.

It reads everything (the world itself is its model: positions, batteries, the ground users'
future moves) and no UAV could fly it, so it marks how far a decentralized policy is from
what global knowledge buys. Each step it picks the joint action by coordinate ascent on the
step's global reward R_t: starting from Safe-Greedy's actions, it tries, for one UAV at a
time, all 21 actions with the others held fixed, on copies of the world (all candidates of
all worlds in one batched step), keeps the best, and sweeps over the UAVs ``sweeps`` times.
Ties keep the earlier action, so a candidate must strictly improve R_t to replace it.
Its model is a world of the flown world's own class (``PolicyView.world``), so this module
needs no simulator of its own.
"""

import numpy as np
from uav_agent.baselines import GreedyRelayPolicy

PLANNER_NAME = 'planner'


def replicate_state(state, copies):
    """
    Return a world ``state_dict`` repeated ``copies`` times along the worlds.

    Copy c of world b is world ``c * B + b``; every array of the state has the worlds on its
    last axis.
    """
    tiled = {}
    for key, value in state.items():
        if isinstance(value, np.ndarray):
            tiled[key] = np.tile(value, (1,) * (value.ndim - 1) + (copies,))
        else:
            tiled[key] = value
    return tiled


class PlannerPolicy:
    """Coordinate ascent over joint actions, one step ahead, with the world as the model."""

    def __init__(self, world_config, baseline_config, sweeps=2):
        """
        Plan in worlds of ``world_config``; start each step from Safe-Greedy's actions.

        :param sweeps: passes over the UAVs per step (>= 1).
        """
        if sweeps < 1:
            raise ValueError(f'sweeps must be >= 1, got {sweeps}')
        self.world_config = world_config
        self.sweeps = sweeps
        self.start = GreedyRelayPolicy(world_config, baseline_config, 0, spacing=False,
                                       low_power=False)
        self._model = None

    def __call__(self, view):
        """Return ``(B, N)`` actions; needs ``view.world`` (the world being flown)."""
        if view.world is None:
            raise ValueError('the planner needs the world itself (PolicyView.world)')
        world = view.world
        b, n = view.action_mask.shape[:2]
        a = self.world_config.num_actions
        actions = np.asarray(self.start(view), dtype=np.int64)
        if self._model is None or self._model.num_worlds != a * b:
            self._model = type(world)(self.world_config, a * b)
        state = replicate_state(world.state_dict(), a)
        candidates = np.arange(a).repeat(b)  # copy c of world b tries action c
        worlds = np.tile(np.arange(b), a)
        for _ in range(self.sweeps):
            for i in range(n):
                joint = actions[worlds].copy()
                joint[:, i] = candidates
                self._model.load_state_dict(state)
                reward = self._model.step(joint).global_reward.reshape(a, b)
                current = reward[actions[:, i], np.arange(b)]
                best = reward.argmax(axis=0)
                better = reward[best, np.arange(b)] > current
                actions[:, i] = np.where(better, best, actions[:, i])
        return actions
