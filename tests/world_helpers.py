"""Small helpers shared by the world tests: configs, scripted policies, rollouts."""

import numpy as np
from uav_agent.baselines import make_baseline
from uav_common.policy_interface import PolicyView
from uav_common.world_config import load_world_config
from uav_relay_sim.world import RelayWorld


def config(**overrides):
    """Return the default WorldConfig with ``overrides``."""
    return load_world_config(overrides=overrides)


def rollout(world_config, policy_name, num_worlds, steps, seed=0, policy_seed=0):
    """Fly a baseline for ``steps`` steps with resets; return the list of Steps and world."""
    world = RelayWorld(world_config, num_worlds)
    start = world.reset(seed)
    policy = make_baseline(policy_name, world_config, seed=policy_seed)
    observations, mask = start.observations, start.action_mask
    results = []
    for _ in range(steps):
        actions = policy(PolicyView(observations, mask, world.snapshot()))
        result = world.step(np.asarray(actions))
        results.append(result)
        observations, mask = result.observations, result.action_mask
        done = result.terminated | result.truncated
        if done.any():
            current = world.reset_worlds(done)
            observations, mask = current.observations, current.action_mask
    return results, world


def action(move, power_level, num_power_levels=3):
    """Encode one action: move in 0..6 (stay, N, S, E, W, up, down), power level index."""
    return move * num_power_levels + power_level


def check_invariants(c, results):
    """Assert the world's invariants over a rollout's Steps (of a world of config ``c``)."""
    previous = None
    for result in results:
        info = result.info
        assert (info['uplink_rate_bps'] >= 0).all() and (info['downlink_rate_bps'] >= 0).all()
        np.testing.assert_array_equal(
            info['pair_rate_bps'],
            np.minimum(info['uplink_rate_bps'], info['downlink_rate_bps']))
        served = info['assignment'] >= 0
        assert (info['pair_rate_bps'][~served] == 0).all()
        assert (info['pairs_per_uav'] <= c.max_pairs_per_uav).all()
        assert (info['pairs_per_uav'].sum(axis=1) == served.sum(axis=1)).all()
        pos = result.state[:, :3 * c.num_uavs].reshape(-1, c.num_uavs, 3)
        assert (pos[..., :2] >= -1e-6).all() and (pos[..., :2] <= c.area_size_m + 1e-6).all()
        assert (pos[..., 2] >= c.altitude_min_m - 1e-6).all()
        assert (pos[..., 2] <= c.altitude_max_m + 1e-6).all()
        users = result.state[:, 5 * c.num_uavs:].reshape(-1, 2 * c.num_pairs, 3)
        assert (users[..., :2] >= -1e-6).all()
        assert (users[..., :2] <= c.area_size_m + 1e-4).all()
        gaps = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
        gaps[:, np.arange(c.num_uavs), np.arange(c.num_uavs)] = np.inf
        assert gaps.min() >= c.collision_distance_m - 1e-6
        assert not info['collision'].any()
        assert np.isfinite(result.global_reward).all()
        assert np.isfinite(result.individual_rewards).all()
        assert np.isfinite(result.observations).all()
        if previous is not None:
            continuing = ~(previous.terminated | previous.truncated)
            assert (info['energy_j'][continuing]
                    <= previous.info['energy_j'][continuing]).all()
        previous = result
    assert (results[-1].info['energy_j'] < c.battery_capacity_j).all()
