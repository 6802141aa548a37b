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
