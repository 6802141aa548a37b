"""The simulator's mission log (pure): what summary.json and mission.npz are made of."""

import json

import numpy as np
from uav_agent.baselines import make_baseline
from uav_common.policy_interface import PolicyView
from uav_relay_sim.episode_metrics import METRIC_KEYS
from uav_relay_sim.evaluation import evaluate
from uav_relay_sim.mission_log import MissionLog
from uav_relay_sim.world import RelayWorld
from world_helpers import config


def fly(world_config, num_worlds, ticks, policy='safe_greedy'):
    """Fly ``ticks`` ticks as the simulator does (reset on done); return the MissionLog."""
    world = RelayWorld(world_config, num_worlds)
    current = world.reset(0, world_ids=np.arange(num_worlds))
    chosen = make_baseline(policy, world_config)
    log = MissionLog(world_config, num_worlds, ticks)
    for row in range(ticks):
        step = world.step(np.asarray(chosen(PolicyView(current.observations,
                                                       current.action_mask,
                                                       world.snapshot()))))
        snapshot = world.snapshot()
        done = step.terminated | step.truncated
        current = world.reset_worlds(done) if done.any() else step
        log.add(row, step, snapshot, done)
        log.tick_ms[row] = row + 1.0
    return log, world


def test_the_log_holds_the_episodes_of_the_in_process_evaluation():
    """B worlds' first episodes: the metrics of uav_evaluate's B episodes, exactly."""
    wc = config(episode_length=20)
    log, _ = fly(wc, 3, 40)
    assert log.episodes == 6
    records, _ = evaluate(make_baseline('safe_greedy', wc), wc, 3, 0, num_worlds=3)
    for row, record in zip(log.records[:3], records):
        assert list(row) == [record[k] for k in METRIC_KEYS]
    assert set(log.metrics()) == set(METRIC_KEYS)
    assert log.episode_ends.sum() == 2 and log.episode_ends[19] and log.episode_ends[39]


def test_more_episodes_than_allocated_grow_the_records():
    """Episodes cut short (empty batteries) are kept beyond the allocation."""
    wc = config(episode_length=50, battery_capacity_j=250.0)  # empty after 2-3 steps
    log, _ = fly(wc, 2, 30)
    assert log.episodes > 2 * (30 // 50 + 1)
    assert not np.isnan(log.records[:log.episodes]).any()


def test_write_gives_summary_json_and_mission_npz(tmp_path):
    """What the plots and the results read: every array cut to the ticks flown."""
    wc = config(episode_length=10)
    log, world = fly(wc, 2, 12)
    summary = {'policy': 'safe_greedy', **log.metrics(), **log.tick_stats(12)}
    log.write(tmp_path / 'run', summary, 12, world.jammers)
    written = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert written['tick_ms_max'] == 12.0 and written['tick_ms_p50'] == 6.5
    assert written['throughput_mbps'] == summary['throughput_mbps']
    with np.load(tmp_path / 'run' / 'mission.npz') as mission:
        assert mission['uav_positions'].shape == (12, wc.num_uavs, 3)
        assert mission['throughput_mbps'].shape == (12, 2)
        assert mission['assignment'].shape == (12, wc.num_pairs)
        assert mission['episode_ends'][9]
        np.testing.assert_array_equal(mission['jammer_positions'], world.jammers)
