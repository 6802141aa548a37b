"""The heuristic baselines: registered by name, behaving as the paper describes."""

import numpy as np
import pytest
from uav_agent.baselines import BASELINES, make_baseline
from uav_common.policy_interface import PolicyView
from uav_relay_sim.world import RelayWorld
from world_helpers import config, rollout

PAPER_BASELINES = {'random', 'safe_greedy', 'spacing_coop', 'safe_greedy_p1',
                   'spacing_coop_p1'}


def test_registry_has_the_papers_baselines():
    """Every baseline of the paper and fixed_pair, by name; an unknown name lists them."""
    assert set(BASELINES) == PAPER_BASELINES | {'fixed_pair'}
    with pytest.raises(ValueError, match='known: random'):
        make_baseline('greedy', config())


@pytest.mark.parametrize('name, level', [('safe_greedy', 2), ('spacing_coop', 2),
                                         ('fixed_pair', 2),
                                         ('safe_greedy_p1', 0), ('spacing_coop_p1', 0)])
def test_power_levels(name, level):
    """Max power, or the lowest (0.05 W) for the _p1 variants."""
    results, _ = rollout(config(), name, 4, 10)
    for result in results:
        assert (result.info['applied_actions'] % 3 == level).all()


def test_safe_greedy_closes_in_on_its_pair():
    """One UAV, one pair: it reaches the S-D midpoint at the lowest altitude and stays."""
    c = config(num_uavs=1, num_pairs=1, obs_num_users=2, user_speed_m_per_step=0.0)
    world = RelayWorld(c)
    world.reset(0)
    view = world.place([[[10.0, 100.0, 35.0]]], [[[80.0, 20.0, 0]]], [[[100.0, 40.0, 0]]])
    policy = make_baseline('safe_greedy', c)
    for _ in range(60):
        result = world.step(policy(PolicyView(view.observations, view.action_mask,
                                              world.snapshot())))
        view = result
    x, y, z = result.state[0, :3]
    assert abs(x - 90.0) <= c.move_step_m and abs(y - 30.0) <= c.move_step_m
    assert z == pytest.approx(c.altitude_min_m, abs=c.climb_step_m)


def test_fixed_pair_flies_each_uav_to_its_own_pair_not_the_nearest():
    """Two UAVs beside pair 0: safe_greedy keeps both there, fixed_pair sends UAV 1 to pair 1."""
    c = config(num_uavs=2, num_pairs=2, obs_num_users=2, user_speed_m_per_step=0.0,
               jammer_positions_m=())
    ends = {}
    for name in ('safe_greedy', 'fixed_pair'):
        world = RelayWorld(c)
        world.reset(0)
        view = world.place([[[20.0, 20.0, 35.0], [20.0, 40.0, 35.0]]],
                           [[[20.0, 10.0, 0], [100.0, 90.0, 0]]],
                           [[[40.0, 30.0, 0], [110.0, 110.0, 0]]])
        policy = make_baseline(name, c)
        for _ in range(80):
            view = world.step(policy(PolicyView(view.observations, view.action_mask,
                                                world.snapshot())))
        ends[name] = view.state[0, :6].reshape(2, 3)[:, :2]
    near_pair1 = np.linalg.norm(ends['fixed_pair'][1] - [105.0, 100.0])
    assert near_pair1 <= 2 * c.move_step_m
    assert np.linalg.norm(ends['safe_greedy'][1] - [105.0, 100.0]) > 40.0
    assert np.linalg.norm(ends['fixed_pair'][0] - [30.0, 20.0]) <= 2 * c.move_step_m


def test_baselines_beat_random_on_throughput():
    """A sanity check of the heuristics: flying to the users serves them better than noise."""
    def mean_throughput(name):
        results, _ = rollout(config(), name, 8, 100, seed=9)
        return np.mean([r.info['throughput_mbps'] for r in results[20:]])
    assert mean_throughput('safe_greedy') > 1.5 * mean_throughput('random')


def test_random_is_reproducible_from_its_seed():
    """The random baseline's draws come from its own seed."""
    view = PolicyView(None, np.ones((3, 5, 21), dtype=bool), None)
    a = make_baseline('random', config(), seed=4)(view)
    b = make_baseline('random', config(), seed=4)(view)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (3, 5) and a.min() >= 0 and a.max() < 21
