"""Smoke runs of the uav_evaluate console script, as a user runs it."""

import json
import shutil
import subprocess

import pytest
from uav_agent.baselines import BASELINES

pytestmark = pytest.mark.slow  # each test runs the console script in its own process

METRICS = ('throughput_mbps', 'collision_rate', 'collision_penalty', 'jammer_distance_m',
           'global_reward')


def run(*args):
    """Run the installed uav_evaluate; return the completed process."""
    executable = shutil.which('uav_evaluate')
    assert executable, 'uav_evaluate is not on PATH: source scripts/env.sh'
    return subprocess.run([executable, *args], capture_output=True, text=True, timeout=300)


def test_one_policy_json(tmp_path):
    """The JSON has each metric as {mean, ci95}, plus policy, episodes, seed."""
    out = tmp_path / 'sg.json'
    result = run('--policy', 'safe_greedy', '--episodes', '3', '--seed', '7',
                 '--json', str(out))
    assert result.returncode == 0, result.stderr
    assert 'safe_greedy' in result.stdout and 'throughput_mbps' in result.stdout
    data = json.loads(out.read_text())
    assert (data['policy'], data['episodes'], data['seed']) == ('safe_greedy', 3, 7)
    for key in METRICS:
        assert set(data[key]) == {'mean', 'ci95'}
        assert isinstance(data[key]['mean'], float)
    assert data['throughput_mbps']['mean'] > 0


def test_all_policies_on_the_same_seeds(tmp_path):
    """--policy all: every baseline, and a rerun of one policy gives the same numbers."""
    out = tmp_path / 'all.json'
    assert run('--policy', 'all', '--episodes', '2', '--seed', '3', '--json',
               str(out)).returncode == 0
    rows = json.loads(out.read_text())
    assert [r['policy'] for r in rows] == list(BASELINES) + ['planner']
    single = tmp_path / 'one.json'
    assert run('--policy', 'spacing_coop', '--episodes', '2', '--seed', '3', '--json',
               str(single), '--worlds', '1').returncode == 0
    again = json.loads(single.read_text())
    spacing = next(r for r in rows if r['policy'] == 'spacing_coop')
    for key in METRICS:
        assert again[key]['mean'] == pytest.approx(spacing[key]['mean'], rel=1e-12)


@pytest.mark.parametrize('args, message', [
    (['--policy', 'greedy'], 'unknown policy'),
    (['--policy', 'random', '--episodes', '0'], '--episodes must be >= 1'),
])
def test_bad_arguments(args, message):
    """A bad argument is an error that names it."""
    result = run(*args)
    assert result.returncode == 2
    assert message in result.stderr


def test_bad_config_file(tmp_path):
    """An unknown key in the config file stops the run and names the key."""
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    world: {num_uavs: 3, jamers: 2}\n')
    result = run('--policy', 'random', '--episodes', '1', '--config', str(bad))
    assert result.returncode == 2
    assert 'unknown parameter world.jamers' in result.stderr


def test_a_model_flies_another_scenario_of_its_shape_and_says_so(tmp_path):
    """The released (paper) model flies one_pair_per_uav; the output names both scenarios."""
    out = tmp_path / 'moved.json'
    result = run('--checkpoint', 'models/ctde_default.pt', '--scenario', 'one_pair_per_uav',
                 '--episodes', '2', '--seed', '3', '--json', str(out))
    assert result.returncode == 0, result.stderr
    assert 'trained on scenario paper, flies scenario one_pair_per_uav' in result.stderr
    data = json.loads(out.read_text())
    assert (data['trained_scenario'], data['flown_scenario']) == ('paper', 'one_pair_per_uav')
    assert data['throughput_mbps']['mean'] > 0
    home = run('--checkpoint', 'models/ctde_default.pt', '--episodes', '1')
    assert home.returncode == 0, home.stderr
    assert 'trained on scenario paper, flies scenario paper' in home.stderr
    # A scenario model flown on paper flies paper's world (not its own with paper's
    # overrides, which are none), in its own observation layout.
    back = run('--checkpoint', 'models/one_pair_per_uav.pt', '--scenario', 'paper',
               '--episodes', '1')
    assert back.returncode == 0, back.stderr
    assert 'trained on scenario one_pair_per_uav, flies scenario paper' in back.stderr


def test_a_model_on_a_world_of_another_shape_is_refused_naming_what_differs(tmp_path):
    """Five UAVs' actors on the ten-UAV world: refused, naming the sizes, nothing written."""
    out = tmp_path / 'large.json'
    result = run('--checkpoint', 'models/ctde_default.pt', '--scenario', 'large',
                 '--episodes', '1', '--json', str(out))
    assert result.returncode == 2
    assert 'does not fit this world (UAVs: 5 in the model, 10 in the world' in result.stderr
    assert 'observation size:' in result.stderr
    assert not out.exists()
