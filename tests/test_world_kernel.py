"""The compiled world step (world_kernel, numba) against the numpy reference path."""

import numpy as np
import pytest
from uav_relay_sim.world import RelayWorld
from uav_relay_sim.world_kernel import BLOCK
from world_helpers import config


EXACT = ('terminated', 'truncated', 'action_mask', 'state', 'observations')
"""Step fields decided by comparisons and plain arithmetic (and float32 o_i, whose dB gains
round the same even where log10's last float64 bit differs): equal to the last bit."""
EXACT_INFO = ('assignment', 'pairs_per_uav', 'collision', 'energy_j', 'applied_actions',
              'masked')
RTOL = 1e-12

CASES = {
    'default': {},
    'extended o_i, marginal credit': {'obs_num_users': 10, 'obs_order': 'index',
                                      'obs_mode': 'extended', 'credit': 'marginal'},
    'capacity 1, convoy': {'max_pairs_per_uav': 1, 'user_mobility': 'convoy',
                           'obs_mode': 'extended', 'obs_num_uavs': 4},
    'no jammers, alpha 3': {'jammer_positions_m': (), 'path_loss_exponent': 3.0},
    'one UAV, short batteries': {'num_uavs': 1, 'num_pairs': 2, 'battery_capacity_j': 2500.0,
                                 'obs_mode': 'extended', 'credit': 'marginal'},
    'no mask, still users': {'safety_mask': False, 'user_speed_m_per_step': 0.0,
                             'collision_distance_m': 8.0, 'risk_distance_m': 40.0},
    'pairs o_i, marginal credit (released)': {'obs_mode': 'pairs', 'credit': 'marginal'},
    'pairs o_i, one UAV, 3 pairs': {'obs_mode': 'pairs', 'num_uavs': 1, 'num_pairs': 3},
    'pairs o_i in pair order, capacity 1': {'obs_mode': 'pairs', 'obs_pair_order': 'index',
                                            'max_pairs_per_uav': 1, 'credit': 'marginal'},
}


def compare(numpy_out, numba_out, where):
    """Assert that a numba Step/Reset equals the numpy one (exact or to RTOL)."""
    for field in numpy_out._fields:
        if field == 'info':
            continue
        want, got = getattr(numpy_out, field), getattr(numba_out, field)
        assert got.dtype == want.dtype and got.shape == want.shape, (where, field)
        if field in EXACT:
            np.testing.assert_array_equal(got, want, err_msg=f'{where}: {field}')
        else:
            np.testing.assert_allclose(got, want, rtol=RTOL, atol=0, err_msg=f'{where}: {field}')
    if not hasattr(numpy_out, 'info'):
        return
    assert numba_out.info.keys() == numpy_out.info.keys()
    for key, want in numpy_out.info.items():
        got = numba_out.info[key]
        assert got.shape == want.shape, (where, key)
        assert got.dtype.kind == want.dtype.kind, (where, key, got.dtype, want.dtype)
        if key in EXACT_INFO:
            np.testing.assert_array_equal(got, want, err_msg=f'{where}: {key}')
        else:
            np.testing.assert_allclose(got, want, rtol=RTOL, atol=1e-300,
                                       err_msg=f'{where}: {key}')


@pytest.mark.parametrize('worlds', [3, BLOCK + 3])
@pytest.mark.parametrize('case', sorted(CASES))
def test_compiled_step_equals_the_numpy_reference(case, worlds):
    """
    Random actions (masked ones included) through both paths, resets included.

    3 worlds go world by world; BLOCK + 3 take a block of BLOCK worlds, then 3 alone.
    """
    c = config(episode_length=30, **CASES[case])
    reference = RelayWorld(c, worlds, kernel='numpy')
    compiled = RelayWorld(c, worlds, kernel='numba')
    assert (reference.kernel, compiled.kernel) == ('numpy', 'numba')
    compare(reference.reset(7), compiled.reset(7), 'reset')
    rng = np.random.default_rng(len(case))
    identical = total = 0
    for t in range(80):
        actions = rng.integers(0, c.num_actions, (worlds, c.num_uavs))
        want, got = reference.step(actions), compiled.step(actions)
        compare(want, got, f'step {t}')
        identical += int(np.sum(want.global_reward == got.global_reward))
        total += worlds
        done = want.terminated | want.truncated
        if done.any():
            compare(reference.reset_worlds(done), compiled.reset_worlds(done), f'reset {t}')
    for name, value in reference.state_dict().items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(compiled.state_dict()[name], value, err_msg=name)
    np.testing.assert_array_equal(compiled.jammer_distance(), reference.jammer_distance())
    # Most steps agree to the last bit; what may differ is the last bits of log2 and sums.
    assert identical >= total // 2, f'only {identical} of {total} R_t bit-identical'


@pytest.mark.parametrize('mode', ['extended', 'pairs'])
def test_compiled_batch_equals_each_world_alone(mode):
    """
    World b of a compiled batch is exactly world b stepped alone (compiled).

    With BLOCK + 2 worlds the first BLOCK go through the block code and the last two, like
    every world alone, through the per-world code: the two agree to the last bit.
    """
    c = config(episode_length=12, obs_mode=mode, credit='marginal')
    worlds = BLOCK + 2
    actions = np.random.default_rng(3).integers(0, 21, (24, worlds, 5))
    together = RelayWorld(c, worlds, kernel='numba')
    alone = [RelayWorld(c, 1, kernel='numba') for _ in range(worlds)]
    together.reset(9)
    for b, world in enumerate(alone):
        world.reset(9, world_ids=[b])
    for step_actions in actions:
        joint = together.step(step_actions)
        for b, world in enumerate(alone):
            single = world.step(step_actions[b:b + 1])
            np.testing.assert_array_equal(joint.observations[b:b + 1], single.observations)
            np.testing.assert_array_equal(joint.individual_rewards[b:b + 1],
                                          single.individual_rewards)
            for key, value in joint.info.items():
                np.testing.assert_array_equal(value[b:b + 1], single.info[key], err_msg=key)
        done = joint.terminated | joint.truncated
        if done.any():
            together.reset_worlds(done)
            for b in np.flatnonzero(done):
                alone[b].reset_worlds(np.array([True]))


def test_kernel_choice_is_checked(monkeypatch):
    """An unknown kernel is an error naming its source; the numpy reference is the default."""
    with pytest.raises(ValueError, match="kernel must be one of auto, numba, numpy, got 'gpu'"):
        RelayWorld(config(), 1, kernel='gpu')
    monkeypatch.setenv('UAV_WORLD_KERNEL', 'fast')
    with pytest.raises(ValueError, match=r'\$UAV_WORLD_KERNEL must be one of'):
        RelayWorld(config(), 1)
    monkeypatch.setenv('UAV_WORLD_KERNEL', 'numba')
    assert RelayWorld(config(), 1).kernel == 'numba'
    monkeypatch.setenv('UAV_WORLD_KERNEL', 'auto')  # numba is installed (requirements.txt)
    assert RelayWorld(config(), 1).kernel == 'numba'
    monkeypatch.delenv('UAV_WORLD_KERNEL')  # the reference by default
    assert RelayWorld(config(), 1).kernel == 'numpy'


@pytest.mark.parametrize('mode', ['extended', 'pairs'])
def test_threads_sharing_the_blocks_give_the_same_bits(mode):
    """
    Blocks shared by threads give every field exactly as one thread does.

    Two and three threads over three full blocks and two worlds alone, resets included.
    """
    c = config(episode_length=7, obs_mode=mode, credit='marginal')
    worlds = 3 * BLOCK + 2
    actions = np.random.default_rng(5).integers(0, 21, (16, worlds, 5))
    runs = [RelayWorld(c, worlds, kernel='numba', threads=t) for t in (1, 2, 3)]
    assert [world.threads for world in runs] == [1, 2, 3]
    for world in runs:
        world.reset(4)
    for step_actions in actions:
        one, *shared = [world.step(step_actions) for world in runs]
        for other in shared:
            for field in one._fields:
                if field != 'info':
                    np.testing.assert_array_equal(getattr(other, field), getattr(one, field),
                                                  err_msg=field)
            assert other.info.keys() == one.info.keys()
            for key, value in one.info.items():
                np.testing.assert_array_equal(other.info[key], value, err_msg=key)
        done = one.terminated | one.truncated
        if done.any():
            for world in runs:
                world.reset_worlds(done)


def test_thread_count_is_checked(monkeypatch):
    """A bad thread count names its source; below two full blocks one thread steps."""
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match='threads must be an integer >= 1'):
            RelayWorld(config(), 1, threads=bad)
    monkeypatch.setenv('UAV_WORLD_THREADS', 'many')
    with pytest.raises(ValueError, match=r'\$UAV_WORLD_THREADS must be an integer >= 1, '
                                         r'got .many.'):
        RelayWorld(config(), 1)
    monkeypatch.setenv('UAV_WORLD_THREADS', '4')
    assert RelayWorld(config(), 4 * BLOCK, kernel='numba').threads == 4
    assert RelayWorld(config(), 2 * BLOCK - 1, kernel='numba').threads == 1
    monkeypatch.delenv('UAV_WORLD_THREADS')
    assert RelayWorld(config(), 8 * BLOCK, kernel='numba').threads <= 2
