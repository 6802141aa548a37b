"""The PettingZoo adapter passes PettingZoo's own API test and exposes the CTDE split."""

import numpy as np
from pettingzoo.test import parallel_api_test
import pytest
from uav_common.params import ConfigError
from uav_relay_sim.pettingzoo_env import parallel_env


def test_parallel_api():
    """pettingzoo.test.parallel_api_test, over more than one episode."""
    parallel_api_test(parallel_env(episode_length=30), num_cycles=100)


def test_state_mask_and_rewards():
    """state() is the global state, infos carry the mask, rewards are r_i."""
    env = parallel_env(num_uavs=3, num_pairs=3, obs_num_users=4)
    observations, infos = env.reset(seed=3)
    assert env.state().shape == env.state_space.shape == (5 * 3 + 6 * 3,)
    assert set(observations) == {'uav_0', 'uav_1', 'uav_2'}
    for agent in env.agents:
        assert env.observation_space(agent).contains(observations[agent])
        assert infos[agent]['action_mask'].shape == (21,)
    actions = {a: int(np.flatnonzero(infos[a]['action_mask'])[-1]) for a in env.agents}
    _, rewards, terminations, truncations, infos = env.step(actions)
    assert set(rewards) == set(actions) and not any(terminations.values())
    assert all('global_reward' in infos[a] for a in actions)


def test_unknown_keyword_is_an_error():
    """Config keywords go through the same strict schema as the YAML."""
    with pytest.raises(ConfigError, match='unknown parameter world.uavs'):
        parallel_env(uavs=3)
