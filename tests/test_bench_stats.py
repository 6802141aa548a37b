"""The intervals the benchmarks put on a with/without ratio (``uav_tools.harness``)."""

import json

import numpy as np
from uav_tools import harness
from uav_tools.results import auth_table


def test_pairs_cancel_a_drift_that_widens_the_per_side_interval():
    rng = np.random.default_rng(1)
    speed = 300 * np.exp(rng.normal(0, 0.25, 40))  # the machine's speed, pair by pair
    without = speed * np.exp(rng.normal(0, 0.02, 40))
    with_key = 0.97 * speed * np.exp(rng.normal(0, 0.02, 40))
    median, (low, high) = harness.paired_ratio_ci(with_key, without)
    assert low <= median <= high and low <= 0.97 <= high
    assert high - low < 0.05
    per_side = harness.median_ratio_ci(with_key, without)
    assert per_side[1] - per_side[0] > 3 * (high - low)


def test_too_few_pairs_have_no_interval():
    assert harness.paired_ratio_ci([2.0, 3.0], [2.0, 2.0]) == (1.25, None)
    median, interval = harness.paired_ratio_ci([1.0, 2.0, 4.0], [1.0, 2.0, 2.0])
    assert median == 1.0 and interval[0] <= 1.0 <= interval[1]


def test_auth_table_recomputes_the_ratios_and_names_a_bad_run(tmp_path, capsys):
    run = {'b1_ticks_per_s_with_key': [90.0, 200.0, 300.0, 95.0],
           'b1_ticks_per_s_without_key': [100.0, 200.0, 310.0, 100.0],
           'tagging': {'push_ms': 0.25}}
    good = tmp_path / 'bench_auth_2.json'
    good.write_text(json.dumps({'auth': run}))  # as a whole bench_swarm run keeps it
    assert auth_table.main([str(good)]) == 0
    cells = capsys.readouterr().out.splitlines()[2].split(' | ')
    assert cells[1:3] == ['4', '100-310']
    assert cells[3] == f'{(95 + 200) / (100 + 200):.3f}'  # medians of even-length sides
    assert cells[5] == f'{(0.95 + 300 / 310) / 2:.3f}'  # the pair ratios' median
    assert cells[-1] == '0.25 |'
    bad = tmp_path / 'bench_auth_3.json'
    bad.write_text(json.dumps({'b1_ticks_per_s_with_key': [1.0],
                               'b1_ticks_per_s_without_key': [], 'tagging': {}}))
    assert auth_table.main([str(good), str(bad)]) == 1
    assert 'bench_auth_3.json' in capsys.readouterr().err


def test_auth_table_pools_the_pairs_of_several_runs(tmp_path, capsys):
    first, second = tmp_path / 'bench_auth_5.json', tmp_path / 'bench_auth_6.json'
    first.write_text(json.dumps({'b1_ticks_per_s_with_key': [90.0, 180.0],
                                 'b1_ticks_per_s_without_key': [100.0, 200.0],
                                 'tagging': {'push_ms': 0.2}}))
    second.write_text(json.dumps({'b1_ticks_per_s_with_key': [400.0],  # a faster machine
                                  'b1_ticks_per_s_without_key': [400.0],
                                  'tagging': {'push_ms': 0.3}}))
    assert auth_table.main([str(first), '--pool', str(first), str(second)]) == 0
    cells = capsys.readouterr().out.splitlines()[-1].split(' | ')
    assert cells[0] == '| `bench_auth_5` + `bench_auth_6`'
    assert cells[1:5] == ['3', '100-400', '-', '-']
    assert cells[5] == '0.900'  # the median of 0.9, 0.9 and 1.0, whatever each run's speed
    assert auth_table.main([str(first), '--pool', str(tmp_path / 'missing.json')]) == 1
    assert 'missing.json' in capsys.readouterr().err
