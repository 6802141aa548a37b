"""``uav_bench dds``: one observation -> action exchange through Fast DDS."""

import json
import subprocess
import sys

from helpers import REPO_ROOT
import pytest

BENCH = [sys.executable, '-m', 'uav_tools.uav_bench', 'dds']


@pytest.mark.graph
def test_a_short_run_measures_both_sides(tmp_path):
    out = tmp_path / 'dds.json'
    run = subprocess.run([*BENCH, '--sizes', '1', '4', '--rounds', '30',
                          '--repeats', '1', '--json', out], cwd=REPO_ROOT,
                         capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stdout + run.stderr
    sizes = json.loads(out.read_text())['sizes']
    assert set(sizes) == {'1', '4'}
    assert sizes['4']['bytes']['observation'] > sizes['1']['bytes']['observation']
    for result in sizes.values():
        assert 0 < result['round_ms_p50'] <= result['round_ms_p99']
        assert result['cpu_ms_sim_side'] > 0 and result['cpu_ms_agent_side'] > 0
        assert set(result['inprocess_parts_ms']) == {'observation', 'answer', 'take'}
        assert result['graph_cpu_over_inprocess'] == pytest.approx(
            (result['cpu_ms_sim_side'] + result['cpu_ms_agent_side'])
            / result['inprocess_cpu_ms'])
    assert 'Traceback' not in run.stderr  # the echo process (it checks that exited 0)


def test_out_of_range_arguments_are_named():
    run = subprocess.run([*BENCH, '--rounds', '5'], cwd=REPO_ROOT,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and '--rounds >= 10' in run.stderr


def test_a_missing_checkpoint_is_named(tmp_path):
    missing = tmp_path / 'none.pt'
    run = subprocess.run([*BENCH, '--checkpoint', missing], cwd=REPO_ROOT,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and str(missing) in run.stderr and 'Traceback' not in run.stderr
