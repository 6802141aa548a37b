"""The TorchRL face of the world: specs TorchRL checks, and RelayWorld's numbers exactly."""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs
from uav_common.scenarios import scenario_path
from uav_common.world_config import load_world_config
from uav_relay_sim.torchrl_env import GROUP, RelayTorchEnv
from uav_relay_sim.world import RelayWorld


@pytest.mark.parametrize('scenario', [None, 'crowded', 'large'])
def test_specs_pass_torchrl_s_check(scenario):
    """check_env_specs: a short rollout's keys, shapes and dtypes are what the specs say."""
    env = RelayTorchEnv(num_worlds=3, scenario=scenario, seed=1)
    check_env_specs(env, seed=1)
    c = env.world_config
    assert env.full_observation_spec[GROUP, 'observation'].shape == (3, c.num_uavs, c.obs_dim)
    assert env.full_action_spec[GROUP, 'action'].space.n == c.num_actions
    assert env.group_map[GROUP] == [f'uav_{i}' for i in range(c.num_uavs)]


@pytest.mark.parametrize('reward', ['global', 'individual'])
def test_stepping_equals_the_world(reward):
    """The same actions give RelayWorld's observations, state, masks, rewards and dones."""
    b, steps = 4, 130  # past the 100-step episodes: the partial resets are checked too
    env = RelayTorchEnv(num_worlds=b, seed=7, reward=reward, kernel='numpy')
    world = RelayWorld(load_world_config(), b, kernel='numpy')
    reference = world.reset(7)
    td = env.reset()
    rng = np.random.default_rng(0)
    for t in range(steps):
        np.testing.assert_array_equal(td[GROUP, 'observation'].numpy(),
                                      reference.observations)
        np.testing.assert_array_equal(td[GROUP, 'action_mask'].numpy(), reference.action_mask)
        np.testing.assert_array_equal(td['state'].numpy(), reference.state)
        actions = rng.integers(0, env.world_config.num_actions, (b, env.num_uavs))
        td.set((GROUP, 'action'), torch.as_tensor(actions))
        result, td = env.step_and_maybe_reset(td)
        step = world.step(actions)
        expected = (np.repeat(step.global_reward[:, None], env.num_uavs, 1)
                    if reward == 'global' else step.individual_rewards)
        np.testing.assert_allclose(result['next', GROUP, 'reward'].numpy()[..., 0], expected,
                                   rtol=1e-6)
        np.testing.assert_allclose(result['next', 'global_reward'].numpy()[:, 0],
                                   step.global_reward, rtol=1e-6)
        done = step.terminated | step.truncated
        np.testing.assert_array_equal(result['next', 'done'].numpy()[:, 0], done)
        np.testing.assert_array_equal(result['next', GROUP, 'done'].numpy()[..., 0],
                                      np.repeat(done[:, None], env.num_uavs, 1))
        np.testing.assert_array_equal(result['next', GROUP, 'observation'].numpy(),
                                      step.observations)
        reference = world.reset_worlds(done) if done.any() else step
        assert done.any() == (t == 99)


def test_seeds_and_later_episodes():
    """set_seed restarts the seed's episodes; a later full reset goes on to new episodes."""
    env = RelayTorchEnv(num_worlds=2)
    env.set_seed(3)
    first = env.reset()[GROUP, 'observation'].clone()
    again = env.reset()[GROUP, 'observation']
    assert not torch.equal(first, again)  # the next episode of each world
    env.set_seed(3)
    assert torch.equal(env.reset()[GROUP, 'observation'], first)
    reference = RelayWorld(load_world_config(scenario_path('paper')), 2).reset(3)
    np.testing.assert_array_equal(first.numpy(), reference.observations)


def test_bad_arguments_are_named():
    """An unknown reward, scenario or world key names itself."""
    with pytest.raises(ValueError, match='reward must be one of'):
        RelayTorchEnv(reward='team')
    with pytest.raises(Exception, match='nope'):
        RelayTorchEnv(scenario='nope')
    with pytest.raises(Exception, match='num_uav'):
        RelayTorchEnv(num_uav=3)


def test_normalized_observation_and_state():
    """obs_norm and state_norm give (x - mean) / sqrt(var + 1e-8), clipped; the raw s is huge."""
    from uav_trainer.peers import rollout_statistics
    config = load_world_config()
    (obs_mean, obs_var), (state_mean, state_var) = rollout_statistics(config, worlds=4)
    assert obs_mean.shape == (config.obs_dim,) and state_mean.shape == (config.state_dim,)
    raw = RelayTorchEnv(num_worlds=4, seed=2, kernel='numpy').reset()
    env = RelayTorchEnv(num_worlds=4, seed=2, kernel='numpy', obs_norm=(obs_mean, obs_var),
                        state_norm=(state_mean, state_var))
    normed = env.reset()
    assert raw['state'].abs().max() > 1e3  # the batteries, in J
    for key, mean, var in (((GROUP, 'observation'), obs_mean, obs_var),
                           ('state', state_mean, state_var)):
        expected = np.clip((raw[key].numpy() - mean.astype(np.float32))
                           / np.sqrt(var.astype(np.float32) + 1e-8), -10, 10)
        np.testing.assert_allclose(normed[key].numpy(), expected, rtol=1e-5, atol=1e-6)
        assert normed[key].abs().max() <= 10
    check_env_specs(env, seed=2)
    with pytest.raises(ValueError, match=r'state_norm must be two \(%d,\) arrays'
                       % config.state_dim):
        RelayTorchEnv(state_norm=(obs_mean, obs_var))
