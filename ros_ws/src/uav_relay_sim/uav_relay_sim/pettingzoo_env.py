"""
PettingZoo adapter: one relay world (B = 1) as a ``pettingzoo.ParallelEnv``.

    from uav_relay_sim.pettingzoo_env import parallel_env
    env = parallel_env(num_uavs=3)           # any WorldConfig field as a keyword
    env = parallel_env(scenario='crowded')   # a named scenario (uav_common.scenarios)
    observations, infos = env.reset(seed=0)  # infos[agent]['action_mask']

Agents are ``uav_0 .. uav_{N-1}``; each one's reward is its individual reward r_i (the
shared global reward R_t is in every agent's info as ``global_reward``); ``state()`` is the
global state s. The safety mask is applied inside the world, as for every policy.
"""

import functools

from gymnasium import spaces
import numpy as np
from pettingzoo import ParallelEnv
from uav_common.scenarios import scenario_path
from uav_common.world_config import load_world_config
from uav_relay_sim.world import RelayWorld


def parallel_env(scenario=None, **config):
    """Return a RelayParallelEnv: a scenario's world (or the defaults) with ``config`` over it."""
    return RelayParallelEnv(scenario=scenario, **config)


class RelayParallelEnv(ParallelEnv):
    """The relay world for PettingZoo's parallel API."""

    metadata = {'name': 'uav_relay_v0', 'render_modes': []}

    def __init__(self, render_mode=None, scenario=None, **config):
        """Build the world config: the scenario, then keywords (ConfigError if bad)."""
        if render_mode is not None:
            raise ValueError(f'render_mode {render_mode!r} is not supported')
        self.render_mode = None
        path = scenario_path(scenario) if scenario is not None else None
        self.config = load_world_config(path, overrides=config)
        self.world = RelayWorld(self.config, num_worlds=1)
        self.possible_agents = [f'uav_{i}' for i in range(self.config.num_uavs)]
        self.agents = []
        self.state_space = spaces.Box(-np.inf, np.inf, (self.config.state_dim,), np.float32)
        self._state = None

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        """Local observation o_i: float32 of length obs_dim (see WorldConfig.obs_dim)."""
        return spaces.Box(-np.inf, np.inf, (self.config.obs_dim,), np.float32)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        """21 discrete actions: move * num_power_levels + power level."""
        return spaces.Discrete(self.config.num_actions)

    def reset(self, seed=None, options=None):
        """Start an episode; ``seed=None`` draws one."""
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        start = self.world.reset(int(seed))
        self.agents = list(self.possible_agents)
        self._state = start.state[0]
        return self._split(start.observations), self._infos(start.action_mask, {}, None)

    def step(self, actions):
        """Apply one action per live agent (a missing agent is an error)."""
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f'no action for {missing[0]}')
        joint = np.array([[int(actions[a]) for a in self.possible_agents]], dtype=np.int64)
        result = self.world.step(joint)
        observations = self._split(result.observations)
        rewards = {a: float(result.individual_rewards[0, i])
                   for i, a in enumerate(self.possible_agents)}
        done_t, done_c = bool(result.terminated[0]), bool(result.truncated[0])
        terminations = {a: done_t for a in self.possible_agents}
        truncations = {a: done_c for a in self.possible_agents}
        infos = self._infos(result.action_mask, result.info, float(result.global_reward[0]))
        self._state = result.state[0]
        if done_t or done_c:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def state(self):
        """Return the global state s (float32, length state_dim)."""
        if self._state is None:
            raise RuntimeError('call reset() before state()')
        return self._state.copy()

    def _split(self, observations):
        return {a: observations[0, i].copy() for i, a in enumerate(self.possible_agents)}

    def _infos(self, mask, info, global_reward):
        infos = {}
        for i, agent in enumerate(self.possible_agents):
            entry = {'action_mask': mask[0, i].astype(np.int8)}
            if info:
                entry['global_reward'] = global_reward
                entry['throughput_mbps'] = float(info['throughput_mbps'][0])
            infos[agent] = entry
        return infos
