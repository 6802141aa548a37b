"""The intervals ``scripts/bench_swarm.py`` puts on a with/without ratio."""

import importlib.util

from conftest import REPO_ROOT
import numpy as np


def bench_swarm():
    """Load ``scripts/bench_swarm.py`` as a module (it is a script, not a package)."""
    spec = importlib.util.spec_from_file_location('bench_swarm',
                                                  REPO_ROOT / 'scripts' / 'bench_swarm.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pairs_cancel_a_drift_that_widens_the_per_side_interval():
    bench = bench_swarm()
    rng = np.random.default_rng(1)
    speed = 300 * np.exp(rng.normal(0, 0.25, 40))  # the machine's speed, pair by pair
    without = speed * np.exp(rng.normal(0, 0.02, 40))
    with_key = 0.97 * speed * np.exp(rng.normal(0, 0.02, 40))
    median, (low, high) = bench.paired_ratio_ci(with_key, without)
    assert low <= median <= high and low <= 0.97 <= high
    assert high - low < 0.05
    per_side = bench.median_ratio_ci(with_key, without)
    assert per_side[1] - per_side[0] > 3 * (high - low)


def test_too_few_pairs_have_no_interval():
    bench = bench_swarm()
    assert bench.paired_ratio_ci([2.0, 3.0], [2.0, 2.0]) == (1.25, None)
    median, interval = bench.paired_ratio_ci([1.0, 2.0, 4.0], [1.0, 2.0, 2.0])
    assert median == 1.0 and interval[0] <= 1.0 <= interval[1]
