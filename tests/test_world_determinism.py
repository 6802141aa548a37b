"""Reproducibility: a world depends only on (seed, world index), whatever the batch."""

import numpy as np
import pytest
from uav_relay_sim.world import RelayWorld
from world_helpers import config

pytestmark = pytest.mark.usefixtures('world_backend')
"""Every world physics test runs on both backends (numpy and the compiled kernel)."""

FIELDS = ('observations', 'state', 'action_mask', 'global_reward', 'individual_rewards',
          'terminated', 'truncated')


def fly(world, actions, seed, world_ids=None):
    """Reset, then step through ``actions`` (T, B, N), resetting finished worlds."""
    outputs = [world.reset(seed, world_ids=world_ids)]
    for step_actions in actions:
        result = world.step(step_actions)
        outputs.append(result)
        done = result.terminated | result.truncated
        if done.any():
            outputs.append(world.reset_worlds(done))
    return outputs


def random_actions(steps, worlds, seed=0, num_uavs=5):
    """Uniform actions, masked or not (the world applies the mask)."""
    return np.random.default_rng(seed).integers(0, 21, (steps, worlds, num_uavs))


def test_same_seed_same_worlds():
    """Two runs with one seed are identical; another seed differs."""
    c = config(episode_length=20)
    actions = random_actions(50, 4)
    a = fly(RelayWorld(c, 4), actions, seed=11)
    b = fly(RelayWorld(c, 4), actions, seed=11)
    other = fly(RelayWorld(c, 4), actions, seed=12)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.state, y.state)
        np.testing.assert_array_equal(x.observations, y.observations)
    assert not np.array_equal(a[0].state, other[0].state)


def test_worlds_differ_from_each_other():
    """World indices give different episodes, and episodes after a reset differ too."""
    world = RelayWorld(config(), 3)
    start = world.reset(0)
    assert len({start.state[i].tobytes() for i in range(3)}) == 3
    again = world.reset_worlds(np.array([True, False, False]))
    assert not np.array_equal(again.state[0], start.state[0])
    np.testing.assert_array_equal(again.state[1:], start.state[1:])


@pytest.mark.parametrize('batch', [2, 7])
def test_batched_equals_independent(batch):
    """Stepping B worlds together gives exactly what stepping each alone gives."""
    c = config(episode_length=15)
    steps = 40
    actions = random_actions(steps, batch, seed=batch)
    together = fly(RelayWorld(c, batch), actions, seed=5)
    for b in range(batch):
        alone = fly(RelayWorld(c, 1), actions[:, b:b + 1], seed=5, world_ids=[b])
        assert len(alone) == len(together)
        for joint, single in zip(together, alone):
            for field in FIELDS:
                if hasattr(joint, field):
                    np.testing.assert_array_equal(getattr(joint, field)[b:b + 1],
                                                  getattr(single, field), err_msg=field)
            if hasattr(joint, 'info'):
                for key, value in joint.info.items():
                    np.testing.assert_array_equal(value[b:b + 1], single.info[key],
                                                  err_msg=key)


def test_state_dict_restores_the_future():
    """A world restored from state_dict steps exactly like the original."""
    c = config(episode_length=15)
    actions = random_actions(30, 3, seed=8)
    original = RelayWorld(c, 3)
    fly(original, actions[:10], seed=2)
    original.set_reward_weights({'w_col': 0.7})
    clone = RelayWorld(c, 3)
    clone.load_state_dict(original.state_dict())
    np.testing.assert_array_equal(clone.current().observations, original.current().observations)
    for step_actions in actions[10:]:
        a, b = original.step(step_actions), clone.step(step_actions)
        np.testing.assert_array_equal(a.state, b.state)
        np.testing.assert_array_equal(a.global_reward, b.global_reward)
        done = a.terminated | a.truncated
        if done.any():
            original.reset_worlds(done)
            clone.reset_worlds(done)
    with pytest.raises(ValueError, match='world state world_ids: expected shape'):
        RelayWorld(c, 2).load_state_dict(original.state_dict())
