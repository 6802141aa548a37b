"""The batched world: hand-computed radio, invariants under scripted policies, bad input."""

import math

import numpy as np
import pytest
from uav_common.params import ConfigError
from uav_relay_sim.world import RelayWorld
from world_helpers import action, check_invariants, config, rollout

pytestmark = pytest.mark.usefixtures('world_backend')
"""Every world physics test runs on both backends (numpy and the compiled kernel)."""

STAY, NORTH, SOUTH, EAST, WEST, UP, DOWN = range(7)


def single_link_world(**overrides):
    """One UAV, one pair, still users; UAV at (60, 60, 20), S at (60, 40), D at (60, 90)."""
    world = RelayWorld(config(num_uavs=1, num_pairs=1, obs_num_users=2,
                              user_speed_m_per_step=0.0, **overrides))
    world.reset(0)
    world.place(uav_positions=[[[60.0, 60.0, 20.0]]], source_positions=[[[60.0, 40.0, 0]]],
                destination_positions=[[[60.0, 90.0, 0]]])
    return world


def test_single_link_rates_by_hand():
    """UL, DL and pair rate of one relay with two jammers, from the paper's formulas."""
    world = single_link_world()
    c = world.config
    result = world.step(np.array([[action(STAY, 2)]]))
    h = 20.0 - c.user_height_m
    d_su2 = 20.0 ** 2 + h ** 2
    d_ud2 = 30.0 ** 2 + h ** 2
    jam_uav = sum(0.5 / ((60 - x) ** 2 + (60 - y) ** 2 + (20 - z) ** 2)
                  for x, y, z in c.jammers())
    jam_dst = sum(0.5 / ((60 - x) ** 2 + (90 - y) ** 2 + (c.user_height_m - z) ** 2)
                  for x, y, z in c.jammers())
    ul = 1.23e6 * math.log2(1 + (0.1 / d_su2) / (c.noise_power_w + jam_uav))
    dl = 1.23e6 * math.log2(1 + (0.25 / d_ud2) / (c.noise_power_w + jam_dst))
    info = result.info
    assert info['uplink_rate_bps'][0, 0] == pytest.approx(ul, rel=1e-9)
    assert info['downlink_rate_bps'][0, 0] == pytest.approx(dl, rel=1e-9)
    assert info['pair_rate_bps'][0, 0] == pytest.approx(min(ul, dl), rel=1e-9)
    assert info['throughput_mbps'][0] == pytest.approx(min(ul, dl) / 1e6, rel=1e-9)
    assert info['assignment'][0, 0] == 0
    assert info['jammer_distance_m'][0, 0] == pytest.approx(
        math.dist((60, 60, 20), (8, 8, 1.5)))


def test_co_channel_interference_and_bandwidth_sharing_by_hand():
    """Two UAVs, two pairs: the other source and the other relay are interferers."""
    world = RelayWorld(config(num_uavs=2, num_pairs=2, obs_num_users=2, jammer_positions_m=(),
                              user_speed_m_per_step=0.0))
    world.reset(0)
    uavs = [[20.0, 60.0, 20.0], [100.0, 60.0, 20.0]]
    sources = [[20.0, 50.0, 0], [100.0, 50.0, 0]]
    destinations = [[20.0, 70.0, 0], [100.0, 70.0, 0]]
    world.place([uavs], [sources], [destinations])
    result = world.step(np.array([[action(STAY, 2), action(STAY, 0)]]))
    c = world.config
    h2 = (20.0 - c.user_height_m) ** 2

    def gain(a, b):
        return 1.0 / ((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)

    src = [s[:2] + [c.user_height_m] for s in sources]
    dst = [d[:2] + [c.user_height_m] for d in destinations]
    assert gain(uavs[0], src[0]) == pytest.approx(1 / (100 + h2))
    powers = (0.25, 0.05)
    for n in range(2):
        other = 1 - n
        ul_sinr = (0.1 * gain(src[n], uavs[n])
                   / (c.noise_power_w + 0.1 * gain(src[other], uavs[n])))
        dl_sinr = (powers[n] * gain(uavs[n], dst[n])
                   / (c.noise_power_w + powers[other] * gain(uavs[other], dst[n])))
        assert result.info['assignment'][0, n] == n
        assert result.info['uplink_rate_bps'][0, n] == pytest.approx(
            1.23e6 * math.log2(1 + ul_sinr), rel=1e-9)
        assert result.info['downlink_rate_bps'][0, n] == pytest.approx(
            1.23e6 * math.log2(1 + dl_sinr), rel=1e-9)

    # Both pairs on one UAV: each gets half the band, and the idle UAV does not transmit.
    world.place([[[60.0, 60.0, 20.0], [100.0, 110.0, 35.0]]],
                [[[55.0, 55.0, 0], [65.0, 55.0, 0]]], [[[55.0, 65.0, 0], [65.0, 65.0, 0]]])
    result = world.step(np.array([[action(STAY, 2), action(STAY, 2)]]))
    assert list(result.info['assignment'][0]) == [0, 0]
    assert list(result.info['pairs_per_uav'][0]) == [2, 0]
    u = [60.0, 60.0, 20.0]
    d0 = [55.0, 65.0, c.user_height_m]
    s0 = [55.0, 55.0, c.user_height_m]
    # Its two sources are on separate sub-bands (FDMA): no co-channel interference between.
    ul0 = 0.615e6 * math.log2(1 + 0.1 * gain(s0, u) / c.noise_power_w)
    dl0 = 0.615e6 * math.log2(1 + 0.25 * gain(u, d0) / c.noise_power_w)
    assert result.info['uplink_rate_bps'][0, 0] == pytest.approx(ul0, rel=1e-9)
    assert result.info['downlink_rate_bps'][0, 0] == pytest.approx(dl0, rel=1e-9)


@pytest.mark.parametrize('policy', ['random', 'safe_greedy', 'spacing_coop_p1'])
def test_invariants_under_scripted_policies(policy):
    """Rates >= 0, pair = min hop, inside the area and band, no collision, energy falls."""
    c = config(episode_length=40)
    results, world = rollout(c, policy, num_worlds=16, steps=120, seed=3)
    check_invariants(c, results)


def test_more_jammer_power_never_raises_a_rate():
    """Same seed, same scripted flight, stronger jammers: every hop's rate is no higher."""
    low, _ = rollout(config(jammer_power_w=0.5), 'safe_greedy', 8, 60, seed=5)
    high, _ = rollout(config(jammer_power_w=2.0), 'safe_greedy', 8, 60, seed=5)
    strictly_lower = 0
    for a, b in zip(low, high):
        np.testing.assert_array_equal(a.state, b.state)  # the same flight
        for key in ('uplink_rate_bps', 'downlink_rate_bps', 'pair_rate_bps'):
            assert (b.info[key] <= a.info[key] + 1e-9).all()
        strictly_lower += int((b.info['pair_rate_bps'] < a.info['pair_rate_bps']).sum())
    assert strictly_lower > 0


def test_the_safety_mask_stops_a_head_on_collision():
    """Two UAVs fly at each other: with the mask they stop short; without it they collide."""
    for masked in (True, False):
        world = RelayWorld(config(num_uavs=2, num_pairs=2, safety_mask=masked,
                                  obs_num_users=2))
        world.reset(0)
        world.place(uav_positions=[[[50.0, 60.0, 20.0], [70.0, 60.0, 20.0]]])
        collided = False
        for _ in range(6):
            result = world.step(np.array([[action(EAST, 1), action(WEST, 1)]]))
            collided |= bool(result.info['collision'][0])
        gap = np.linalg.norm(result.state[0, 0:3] - result.state[0, 3:6])
        if masked:
            assert not collided and gap >= world.config.collision_distance_m
            assert result.info['masked'].any()
        else:
            assert collided


def test_mask_blocks_leaving_the_area_and_band():
    """At a corner and the ceiling: N, E and up are masked; stay always allowed."""
    world = RelayWorld(config(num_uavs=1, num_pairs=1, obs_num_users=2))
    world.reset(0)
    mask = world.place(uav_positions=[[[120.0, 120.0, 35.0]]]).action_mask[0, 0]
    allowed_moves = mask.reshape(7, 3)[:, 0]
    assert list(allowed_moves) == [True, False, True, False, True, False, True]
    result = world.step(np.array([[action(NORTH, 0)]]))
    assert result.info['masked'][0, 0]
    assert result.info['applied_actions'][0, 0] == action(STAY, 0)
    np.testing.assert_allclose(result.state[0, :3], [120.0, 120.0, 35.0])


def test_tau_stay_counts_consecutive_stays():
    """tau_stay: +1 per step the UAV stays (a masked move counts as a stay), 0 after a move."""
    world = single_link_world()
    expected = []
    taus = []
    for move, tau in ((STAY, 1), (STAY, 2), (STAY, 3), (EAST, 0), (STAY, 1), (DOWN, 0),
                      (DOWN, 0), (DOWN, 1), (SOUTH, 0)):
        result = world.step(np.array([[action(move, 0)]]))
        taus.append(float(result.observations[0, 0, 4]))
        expected.append(tau)
    # The third DOWN would go below 15 m (20 -> 18 -> 16 -> 14): masked, so it is a stay.
    assert taus == expected


def test_energy_model_and_flight_penalty():
    """Hover, move and climb cost their power times the step; P_fly is the extra share."""
    world = single_link_world()
    c = world.config
    costs = {}
    for move in (STAY, EAST, UP):
        before = world.snapshot()['uav_energy'][0, 0]
        result = world.step(np.array([[action(move, 0)]]))
        costs[move] = before - result.info['energy_j'][0, 0]
        assert result.info['flight_penalty'][0] == pytest.approx(
            {STAY: 0.0, EAST: c.move_power_w / c.climb_power_w, UP: 1.0}[move])
    assert costs[STAY] == pytest.approx(c.hover_power_w * c.step_duration_s)
    assert costs[EAST] == pytest.approx((c.hover_power_w + c.move_power_w) * c.step_duration_s)
    assert costs[UP] == pytest.approx((c.hover_power_w + c.climb_power_w) * c.step_duration_s)


def test_empty_batteries_terminate_and_truncation_ends_episodes():
    """All batteries empty: terminated; else the episode is truncated at its length."""
    tiny = config(battery_capacity_j=250.0, episode_length=50)
    world = RelayWorld(tiny, 2)
    world.reset(0)
    stays = np.zeros((2, 5), dtype=np.int64)
    flags = [world.step(stays) for _ in range(3)]
    assert [bool(f.terminated[0]) for f in flags] == [False, False, True]
    assert not any(f.truncated.any() for f in flags)
    assert flags[1].info['pairs_per_uav'].sum() > 0 and flags[2].info['energy_j'].max() == 0
    short = RelayWorld(config(episode_length=3), 2)
    short.reset(0)
    flags = [short.step(stays) for _ in range(3)]
    assert [bool(f.truncated.all()) for f in flags] == [False, False, True]
    assert not flags[-1].terminated.any()


def test_rewards_combine_their_components():
    """R_t is the sum of the weighted terms; weights can be changed (e.g. by the curriculum)."""
    results, world = rollout(config(), 'safe_greedy', 4, 5, seed=2)
    for result in results:
        total = sum(result.info[k] for k in ('reward_throughput', 'reward_cooperation',
                                             'reward_collision', 'reward_flight'))
        np.testing.assert_allclose(result.global_reward, total)
        np.testing.assert_allclose(result.info['reward_throughput'],
                                   world.config.w_thr * result.info['throughput_mbps'])
    world.set_reward_weights({'w_thr': 0.0, 'w_coop': 0.0, 'w_col': 0.0, 'w_fly': 0.0})
    result = world.step(np.zeros((4, 5), dtype=np.int64))
    np.testing.assert_array_equal(result.global_reward, np.zeros(4))
    with pytest.raises(ValueError, match='unknown reward weight'):
        world.set_reward_weights({'w_throughput': 1.0})
    with pytest.raises(ValueError, match='w_col'):
        world.set_reward_weights({'w_col': float('nan')})


def test_observation_and_state_layout():
    """o_i = own x, y, z, energy, tau_stay, then (dx, dy, dz, gain_db) of the K nearest."""
    world = single_link_world()
    start = world.current()
    c = world.config
    o = start.observations[0, 0]
    assert o.shape == (c.obs_dim,) and start.state.shape == (1, c.state_dim)
    np.testing.assert_allclose(o[:5], [60, 60, 20, c.battery_capacity_j, 0])
    h = c.user_height_m - 20.0
    np.testing.assert_allclose(o[5:9], [0, -20, h, -10 * math.log10(400 + h * h)], rtol=1e-6)
    np.testing.assert_allclose(o[9:13], [0, 30, h, -10 * math.log10(900 + h * h)], rtol=1e-6)
    np.testing.assert_allclose(start.state[0], [60, 60, 20, c.battery_capacity_j, 0,
                                                60, 40, c.user_height_m,
                                                60, 90, c.user_height_m])


BAD_ACTIONS = [
    (np.zeros((2, 4), dtype=np.int64), 'shape'),
    (np.zeros((2, 5, 1), dtype=np.int64), 'shape'),
    (np.zeros((2, 5)), 'integers'),
    (np.full((2, 5), np.nan), 'NaN'),
    (np.full((2, 5), 21), 'outside'),
    (np.full((2, 5), -1), 'outside'),
    (np.full((2, 5), 2 ** 63 + 5, dtype=np.uint64), 'outside'),
    ([['a'] * 5] * 2, 'integers'),
]


@pytest.mark.parametrize('kernel', ['numpy', 'numba'])
@pytest.mark.parametrize('actions, message', BAD_ACTIONS)
def test_bad_actions_are_rejected_and_change_nothing(actions, message, kernel):
    """A ValueError naming the problem, and the world exactly as before (either kernel)."""
    world = RelayWorld(config(), 2, kernel=kernel)
    world.reset(4)
    before = world.snapshot()
    obs_before = world.current().observations
    with pytest.raises(ValueError, match=message):
        world.step(actions)
    after = world.snapshot()
    for key in before:
        np.testing.assert_array_equal(before[key], after[key])
    np.testing.assert_array_equal(obs_before, world.current().observations)


@pytest.mark.parametrize('kwargs, message', [
    ({'uav_positions': [[[130.0, 10.0, 20.0]]]}, 'outside the 120.0 m area'),
    ({'uav_positions': [[[10.0, 10.0, 50.0]]]}, 'altitude band'),
    ({'source_positions': [[[-1.0, 10.0, 0.0]]]}, 'outside'),
    ({'destination_positions': [[[np.nan, 10.0, 0.0]]]}, 'NaN'),
    ({'uav_positions': [[[10.0, 10.0]]]}, 'shape'),
])
def test_bad_placements_are_rejected(kwargs, message):
    """Scripted positions outside the area or band are errors that name the problem."""
    world = RelayWorld(config(num_uavs=1, num_pairs=1, obs_num_users=2))
    world.reset(0)
    before = world.snapshot()
    with pytest.raises(ValueError, match=message):
        world.place(**kwargs)
    np.testing.assert_array_equal(before['uav_positions'], world.snapshot()['uav_positions'])


def test_step_before_reset_and_bad_seed():
    """Using a world before reset, or a negative seed, is an error."""
    world = RelayWorld(config())
    with pytest.raises(RuntimeError, match='reset'):
        world.step(np.zeros((1, 5), dtype=np.int64))
    with pytest.raises(ValueError, match='seed'):
        world.reset(-1)
    with pytest.raises(ValueError, match='num_worlds'):
        RelayWorld(config(), 0)


def test_relayed_flags_say_which_pairs_each_uav_relays(world_backend):
    """obs_relayed: one flag per pair slot of the 'pairs' o_i, 1 where the UAV relays it."""
    from uav_common.world_layout import PAIR_FEATURES
    base, c = config(obs_mode='pairs'), config(obs_mode='pairs', obs_relayed=True)
    assert c.obs_dim == base.obs_dim + c.num_pairs
    if world_backend == 'numba':  # the compiled kernel does not compute them: named
        with pytest.raises(ValueError, match='obs_relayed'):
            RelayWorld(c, 2)
        return
    world, plain = RelayWorld(c, 3), RelayWorld(base, 3)
    assert RelayWorld(c, 3, kernel='auto').kernel == 'numpy'
    layout, src_at = c.layout, PAIR_FEATURES.index('src_dx')
    seen = (world.reset(11).observations, plain.reset(11).observations)
    rng = np.random.default_rng(0)
    relaying = []
    for _ in range(12):
        actions = rng.integers(0, c.num_actions, (3, c.num_uavs))
        step, other = world.step(actions), plain.step(actions)
        obs, flags = step.observations, layout.relayed_block(step.observations)
        # Everything else is the plain 'pairs' o_i's, to the bit: the flags only add.
        np.testing.assert_array_equal(np.delete(obs, np.s_[layout.relayed_at:layout.uav_at],
                                                axis=-1), other.observations)
        np.testing.assert_array_equal(step.global_reward, other.global_reward)
        users = world.snapshot()['source_positions']
        pairs, uav = layout.pairs_block(obs), world.snapshot()['uav_positions']
        for b in range(3):
            for i in range(c.num_uavs):
                sources = uav[b, i, :2] + pairs[b, i, :, src_at:src_at + 2]  # slot order
                slot_pair = [np.argmin(np.abs(users[b, :, :2] - x).sum(-1)) for x in sources]
                expected = step.info['assignment'][b, slot_pair] == i
                np.testing.assert_array_equal(flags[b, i], expected.astype(np.float32))
        relaying.append(flags.sum(axis=(1, 2)))
    assert np.all(np.concatenate(relaying) == c.num_pairs)  # every pair served, once
    assert seen[0].shape[-1] == c.obs_dim and layout.relayed_block(seen[0]).sum() > 0
    with pytest.raises(ConfigError, match='obs_relayed'):
        config(obs_mode='extended', obs_relayed=True)


def test_pairs_in_pair_order_hold_the_same_entries_slot_n_pair_n(world_backend):
    """obs_pair_order index: the 'pairs' o_i's entries, slot n always pair n, rest equal."""
    from uav_common.world_layout import PAIR_FEATURES
    near = config(obs_mode='pairs')
    indexed = config(obs_mode='pairs', obs_pair_order='index')
    assert indexed.obs_dim == near.obs_dim
    worlds = RelayWorld(near, 3), RelayWorld(indexed, 3)
    for world in worlds:
        world.reset(11)
    rng = np.random.default_rng(0)
    layout, mid_at = indexed.layout, PAIR_FEATURES.index('mid_dx')
    for _ in range(6):
        actions = rng.integers(0, near.num_actions, (3, near.num_uavs))
        a, b = (world.step(actions) for world in worlds)
        np.testing.assert_array_equal(a.global_reward, b.global_reward)  # the same world
        snap = worlds[1].snapshot()
        mid = 0.5 * (snap['source_positions'] + snap['destination_positions'])
        got = layout.pairs_block(b.observations)  # (B, N, C, F)
        want = mid[:, None, :, :] - snap['uav_positions'][:, :, None, :]  # pair order
        np.testing.assert_allclose(got[..., mid_at:mid_at + 3], want, atol=1e-4)
        # The same slots, only reordered: sorted by distance they are the nearest-first o_i.
        near_first = np.take_along_axis(
            got, np.argsort(got[..., PAIR_FEATURES.index('mid_horizontal_m')], axis=-1,
                            kind='stable')[..., None], axis=2)
        np.testing.assert_allclose(near_first, layout.pairs_block(a.observations), atol=1e-5)
        rest = np.s_[layout.uav_at:]
        np.testing.assert_array_equal(b.observations[..., rest], a.observations[..., rest])
    with pytest.raises(ConfigError, match='obs_pair_order'):
        config(obs_mode='extended', obs_pair_order='index')
    with pytest.raises(ConfigError, match='obs_pair_order'):
        config(obs_mode='pairs', obs_pair_order='random')


def test_pairs_observation_lists_every_pair_nearest_midpoint_first():
    """obs_mode pairs: own five, then per pair (nearest midpoint first) PAIR_FEATURES, UAVs."""
    from uav_common.world_layout import PAIR_FEATURES
    c = config(obs_mode='pairs', obs_num_uavs=2)
    assert c.obs_dim == 5 + len(PAIR_FEATURES) * c.num_pairs + 3 * 2
    world = RelayWorld(c, 3)
    world.reset(11)
    rng = np.random.default_rng(0)
    for _ in range(4):
        step = world.step(rng.integers(0, c.num_actions, (3, c.num_uavs)))
    snap, obs = world.snapshot(), step.observations
    src, dst, uav = (snap[k] for k in ('source_positions', 'destination_positions',
                                       'uav_positions'))
    entries = obs[..., 5:5 + len(PAIR_FEATURES) * c.num_pairs].reshape(
        3, c.num_uavs, c.num_pairs, len(PAIR_FEATURES))
    for b in range(3):
        for i in range(c.num_uavs):
            mid = 0.5 * (src[b] + dst[b]) - uav[b, i]  # (C, 3)
            horizontal = np.hypot(mid[:, 0], mid[:, 1])
            order = np.argsort(horizontal, kind='stable')
            np.testing.assert_allclose(entries[b, i, :, 3], horizontal[order], rtol=1e-5)
            np.testing.assert_allclose(entries[b, i, :, :3], mid[order], atol=1e-4)
            np.testing.assert_allclose(entries[b, i, :, 4:7], src[b][order] - uav[b, i],
                                       atol=1e-4)
            np.testing.assert_allclose(entries[b, i, :, 7:10], dst[b][order] - uav[b, i],
                                       atol=1e-4)
            d_src = np.linalg.norm(src[b][order] - uav[b, i], axis=1)
            np.testing.assert_allclose(entries[b, i, :, 10],
                                       -c.path_loss_exponent * 10 * np.log10(d_src),
                                       rtol=1e-4)
            others = np.delete(uav[b], i, axis=0) - uav[b, i]
            nearest = others[np.argsort(np.linalg.norm(others, axis=1))[:2]]
            np.testing.assert_allclose(obs[b, i, -6:], nearest.reshape(-1), atol=1e-4)
