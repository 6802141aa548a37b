"""The soak (``uav_soak``), short: a train mission with recording, no leak, nothing lost."""

import json
import subprocess
import sys

from helpers import patience, REPO_ROOT, ros_environment
import pytest
from uav_tools import uav_soak as soak


@pytest.mark.graph
@pytest.mark.slow
def test_a_short_soak_passes_its_checks(ros_domain, tmp_path):
    """
    uav_soak: every tick flown, learned from and recorded; RSS flat after warm-up.

    The warm-up is half the ticks: learning starts (2000 env steps) at tick 500 of 1200.
    """
    result = subprocess.run(
        [sys.executable, '-m', 'uav_tools.uav_soak', '--ticks', '1200', '--worlds', '4',
         '--buffer', '2000', '--warmup', '0.5', '--run-dir', str(tmp_path / 'run'),
         '--json', str(tmp_path / 'soak.json'), '--plot', str(tmp_path / 'rss.png')],
        cwd=REPO_ROOT, env=ros_environment(ros_domain), capture_output=True, text=True,
        timeout=patience(600))
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / 'soak.json').read_text())
    assert all(report['checks'].values()), report['checks']
    assert report['recorded_transitions'] == 1200 and report['fallbacks'] == 0
    assert {'sim', 'trainer', 'recorder', 'agent_0', 'agent_4'} <= set(report['rss'])
    sim = report['rss']['sim']  # the two halves after the warm-up add up to the whole
    assert sim['growth'] == pytest.approx(sim['growth_first_half'] + sim['growth_second_half'])
    times = [t for t, _ in report['rss_series_mib']['sim']]
    # At most one sample per 10 s kept (these 1200 ticks last 5-20 s, by the machine, so one
    # or two samples: the thinning itself is tested below).
    assert times and all(b - a >= 10.0 for a, b in zip(times, times[1:]))
    assert (tmp_path / 'rss.png').stat().st_size > 10_000


def test_growth_is_measured_from_the_warm_up_to_the_last_tick():
    """RSS allocated after the last tick (summaries, the bag's close) is not growth."""
    flat_then_shutdown = {'sim': [(0, 50.0), (10, 100.0), (20, 100.0), (30, 101.0),
                                  (40, 101.0), (50, 120.0), (51, 125.0)]}
    sim = soak.growth(flat_then_shutdown, since=10, until=50)['sim']
    assert (sim['start_mib'], sim['end_mib'], sim['max_mib']) == (100.0, 101.0, 101.0)
    assert sim['growth'] == pytest.approx(0.01)
    assert sim['after_mission_max_mib'] == 125.0
    leak = {'sim': [(t, 100.0 + t) for t in range(0, 60, 10)]}
    whole = soak.growth(leak, since=10)['sim']  # no last tick seen: every sample counts
    assert whole['growth'] == pytest.approx(40 / 110)
    assert whole['after_mission_max_mib'] is None


def test_the_json_keeps_one_sample_per_ten_seconds():
    """RSS samples (one a second) are thinned to one per 10 s; missing readings skipped."""
    series = {'sim': [(t, None if t == 0 else 100.0 + t) for t in range(0, 35)]}
    kept = soak.thinned(series)['sim']
    assert [t for t, _ in kept] == [1, 11, 21, 31]
    assert [v for _, v in kept] == [101.0, 111.0, 121.0, 131.0]
