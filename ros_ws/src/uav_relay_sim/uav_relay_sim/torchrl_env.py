"""
TorchRL face of the relay world: B worlds as one batched ``torchrl.envs.EnvBase``.

    from uav_relay_sim.torchrl_env import RelayTorchEnv
    env = RelayTorchEnv(num_worlds=64, scenario='crowded', seed=0)
    rollout = env.rollout(100)                       # random allowed actions
    rollout['next', 'uav', 'reward'].shape           # (64, 100, 5, 1)

The batch dimension is the B worlds of one ``RelayWorld`` (no copies, no processes: one
numpy or compiled step for all of them, as VMAS batches its scenarios). The UAVs are the
agent group ``uav`` (BenchMARL's convention: a group of agents stacked on one dimension):

* ``('uav', 'observation')`` ``(B, N, obs_dim)`` float32: each UAV's local o_i;
* ``('uav', 'action_mask')`` ``(B, N, num_actions)`` bool: the safety mask at this state
  (the world applies it to whatever is chosen, as for every policy);
* ``('uav', 'action')`` ``(B, N)`` int64 in ``[0, num_actions)``: move x power levels;
* ``('uav', 'reward')`` ``(B, N, 1)``: the global reward R_t for every UAV (``reward=
  'global'``, the team objective) or each UAV's individual r_i (``'individual'``);
* ``('uav', 'done' | 'terminated' | 'truncated')`` ``(B, N, 1)`` and the same at the root
  ``(B, 1)``: an episode ends for the whole team at once;
* at the root: ``state`` ``(B, state_dim)`` float32 (the global state s, for centralized
  critics and mixers), ``global_reward`` and ``throughput_mbps`` ``(B, 1)``.

Episodes: the first reset (and the first after ``set_seed``) starts world b of the seed as
``RelayWorld.reset(seed)`` does; a later reset of some worlds (TorchRL's ``_reset`` mask,
after their episode ended) starts their next episode, as the simulator and ``uav_train``
do. So stepping this env with some actions gives exactly what stepping ``RelayWorld`` with
them gives (a test). Reward weights are the world config's, fixed (no curriculum).
"""

import numpy as np
from tensordict import TensorDict
import torch
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase
from uav_common.scenarios import scenario_path
from uav_common.world_config import load_world_config
from uav_relay_sim.world import RelayWorld

GROUP = 'uav'
REWARDS = ('global', 'individual')
OBS_CLIP = 10.0  # as uav_agent.actor's (a test checks): what its actors clip to
VAR_EPSILON = np.float32(1e-8)  # as uav_agent.actor's


def _scaling(norm, size, name):
    """Return ``(mean, sqrt(var + eps))`` in float32 of a ``(mean, var)`` pair, or None."""
    if norm is None:
        return None
    mean, var = (np.asarray(v, dtype=np.float32) for v in norm)
    if mean.shape != (size,) or var.shape != mean.shape:
        raise ValueError(f'{name} must be two ({size},) arrays')
    return mean, np.sqrt(var + VAR_EPSILON)


def _normalized(values, scaling):
    """Return ``clip((values - mean) / scale, +-OBS_CLIP)`` in float32 (as they are: None)."""
    if scaling is None:
        return values
    mean, scale = scaling
    return np.clip((np.asarray(values, np.float32) - mean) / scale, -OBS_CLIP, OBS_CLIP)


class RelayTorchEnv(EnvBase):
    """The relay world's B worlds as a batched TorchRL environment with one agent group."""

    def __init__(self, num_worlds=16, scenario=None, world_config=None, seed=0,
                 reward='global', kernel='auto', device='cpu', obs_norm=None, state_norm=None,
                 **overrides):
        """
        Build the world (nothing is stepped before ``reset``).

        :param num_worlds: B, the batch size.
        :param scenario: a named scenario (``uav_common.scenarios``), or None for the defaults.
        :param world_config: a WorldConfig to use as it is (instead of scenario/overrides).
        :param seed: the seed of the first reset (``set_seed`` changes it).
        :param reward: ``'global'`` (R_t for every UAV) or ``'individual'`` (r_i).
        :param kernel: the world's kernel (``RelayWorld``): 'numpy', 'numba' or 'auto'.
        :param obs_norm: ``(mean, var)`` of o_i ``(obs_dim,)``, or None for raw o_i: the
            observations are then ``clip((o - mean) / sqrt(var + 1e-8), +-10)`` in float32,
            exactly what our actors compute first (``uav_agent.actor``).
        :param state_norm: ``(mean, var)`` of s ``(state_dim,)``, or None for the raw s (whose
            battery entries are in J, up to 2e4): normalized and clipped as o_i.
        :param overrides: WorldConfig fields over the scenario.
        """
        if reward not in REWARDS:
            raise ValueError(f'reward must be one of {REWARDS}, got {reward!r}')
        if world_config is None:
            path = scenario_path(scenario) if scenario is not None else None
            world_config = load_world_config(path, overrides=overrides)
        elif scenario is not None or overrides:
            raise ValueError('give a world_config or a scenario and overrides, not both')
        super().__init__(device=device, batch_size=torch.Size([num_worlds]))
        self.world_config, self.reward_kind = world_config, reward
        self.world = RelayWorld(world_config, num_worlds, kernel=kernel)
        self.num_uavs = world_config.num_uavs
        self.group_map = {GROUP: [f'uav_{i}' for i in range(self.num_uavs)]}
        self._seed_value, self._seeded = int(seed), False
        self._norm = _scaling(obs_norm, world_config.obs_dim, 'obs_norm')
        self._state_norm = _scaling(state_norm, world_config.state_dim, 'state_norm')
        self._make_specs()

    def _make_specs(self):
        c, b, n = self.world_config, self.batch_size[0], self.num_uavs
        group = (b, n)
        self.observation_spec = Composite(
            {GROUP: Composite(
                {'observation': Unbounded((b, n, c.obs_dim), dtype=torch.float32),
                 'action_mask': Binary(c.num_actions, shape=(b, n, c.num_actions),
                                       dtype=torch.bool)}, shape=group),
             'state': Unbounded((b, c.state_dim), dtype=torch.float32),
             'global_reward': Unbounded((b, 1), dtype=torch.float32),
             'throughput_mbps': Unbounded((b, 1), dtype=torch.float32)},
            shape=(b,))
        self.action_spec = Composite(
            {GROUP: Composite({'action': Categorical(c.num_actions, shape=group,
                                                     dtype=torch.int64)}, shape=group)},
            shape=(b,))
        self.reward_spec = Composite(
            {GROUP: Composite({'reward': Unbounded((b, n, 1), dtype=torch.float32)},
                              shape=group)}, shape=(b,))
        flags = {key: Categorical(2, shape=(b, n, 1), dtype=torch.bool)
                 for key in ('done', 'terminated', 'truncated')}
        self.done_spec = Composite(
            {GROUP: Composite(flags, shape=group),
             **{key: Categorical(2, shape=(b, 1), dtype=torch.bool) for key in flags}},
            shape=(b,))

    # ----------------------------------------------------------------- TorchRL
    def _set_seed(self, seed):
        """Make the next reset start the episodes of ``seed`` (world b of the seed)."""
        self._seed_value, self._seeded = int(seed or 0), False

    def _reset(self, tensordict=None, **kwargs):
        which = self._reset_mask(tensordict)
        if not self._seeded:
            start = self.world.reset(self._seed_value)
            self._seeded = True
        else:
            start = self.world.reset_worlds(which)
        b = self.batch_size[0]
        zeros, done = np.zeros(b), np.zeros(b, dtype=bool)
        return self._output(start.observations, start.action_mask, start.state, zeros, zeros,
                            None, done, done)

    def _reset_mask(self, tensordict):
        """Return ``(B,)`` bool: the worlds TorchRL asks to reset (all without a mask)."""
        b = self.batch_size[0]
        if tensordict is not None:
            mask = tensordict.get('_reset', None)
            if mask is None:
                mask = tensordict.get((GROUP, '_reset'), None)
            if mask is not None:
                return mask.reshape(b, -1).any(-1).cpu().numpy()
        return np.ones(b, dtype=bool)

    def _step(self, tensordict):
        actions = tensordict.get((GROUP, 'action'))
        step = self.world.step(actions.cpu().numpy().astype(np.int64))
        n = self.num_uavs
        rewards = (np.repeat(step.global_reward[:, None], n, axis=1)
                   if self.reward_kind == 'global' else step.individual_rewards)
        return self._output(step.observations, step.action_mask, step.state,
                            step.global_reward, step.info['throughput_mbps'], rewards,
                            step.terminated, step.truncated)

    def _output(self, observations, mask, state, global_reward, throughput, rewards,
                terminated, truncated):
        """Build a step's (or reset's) TensorDict in one go: two constructors, no sets."""
        b, n = self.batch_size[0], self.num_uavs
        observations = _normalized(observations, self._norm)
        state = _normalized(state, self._state_norm)
        done = terminated | truncated
        flags = {key: torch.from_numpy(value.reshape(b, 1)) for key, value in (
            ('done', done), ('terminated', terminated), ('truncated', truncated))}
        group = {'observation': torch.from_numpy(np.ascontiguousarray(observations,
                                                                      dtype=np.float32)),
                 'action_mask': torch.from_numpy(np.ascontiguousarray(mask, dtype=bool)),
                 **{key: torch.from_numpy(np.repeat(value.reshape(b, 1, 1), n, axis=1))
                    for key, value in (('done', done), ('terminated', terminated),
                                       ('truncated', truncated))}}
        if rewards is not None:
            group['reward'] = torch.from_numpy(
                np.asarray(rewards, dtype=np.float32).reshape(b, n, 1))
        return TensorDict({
            GROUP: TensorDict(group, batch_size=(b, n)),
            'state': torch.from_numpy(np.ascontiguousarray(state, dtype=np.float32)),
            'global_reward': torch.from_numpy(
                np.asarray(global_reward, dtype=np.float32).reshape(b, 1)),
            'throughput_mbps': torch.from_numpy(
                np.asarray(throughput, dtype=np.float32).reshape(b, 1)),
            **flags}, batch_size=(b,))
