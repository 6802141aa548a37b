"""Named scenarios: each a valid overlay that builds and steps; convoy mobility; selection."""

import dataclasses
import json
import subprocess
import sys

from helpers import REPO_ROOT
import numpy as np
import pytest
from uav_common.params import ConfigError
from uav_common.registry import resolve_sections
from uav_common.scenarios import (identify_scenario, model_misfit, scenario_description,
                                  scenario_names, scenario_path)
from uav_relay_sim.pettingzoo_env import parallel_env
from uav_relay_sim.world import RelayWorld
from world_helpers import check_invariants, config, rollout
import yaml

REQUIRED = ('paper', 'contested', 'convoy', 'crowded', 'one_pair_per_uav', 'large')
SOURCE_DIR = REPO_ROOT / 'ros_ws' / 'src' / 'uav_relay_sim' / 'config' / 'scenarios'


def test_the_required_scenarios_are_installed_and_say_what_they_test():
    """Every scenario of the source tree is installed, with a comment of what it tests."""
    names = scenario_names()
    assert set(REQUIRED) <= set(names)
    assert names == sorted(p.stem for p in SOURCE_DIR.glob('*.yaml'))
    for name in names:
        assert scenario_path(name).read_text() == (SOURCE_DIR / f'{name}.yaml').read_text()
        assert len(scenario_description(name)) > 40, name


@pytest.mark.parametrize('name', REQUIRED)
def test_each_scenario_is_a_small_valid_overlay_on_the_defaults(name):
    """Only world values, each a known key, checked as world.yaml is; paper changes nothing."""
    document = yaml.safe_load(scenario_path(name).read_text())
    parameters = document['/**']['ros__parameters']
    assert set(parameters) == {'world'}
    sections = resolve_sections([], scenario=name)
    defaults = resolve_sections([])
    changed = {k for k, v in vars(sections['world']).items()
               if v != getattr(defaults['world'], k)}
    assert changed <= set(parameters['world'] or {})
    assert bool(changed) == (name != 'paper')
    assert all(sections[s] == defaults[s] for s in sections if s != 'world')


def test_scenario_values_are_expected():
    """The settings each name promises."""
    world = {name: resolve_sections([], scenario=name)['world'] for name in REQUIRED}
    assert (world['crowded'].num_pairs, world['crowded'].num_uavs) == (8, 5)
    assert world['one_pair_per_uav'].max_pairs_per_uav == 1
    assert (world['large'].num_uavs, world['large'].num_pairs) == (10, 10)
    assert world['large'].area_size_m > world['paper'].area_size_m
    assert world['convoy'].user_mobility == 'convoy'
    centre = world['contested'].area_size_m / 2
    for x, y, _ in world['contested'].jammers():  # inside, near the middle, not a corner
        assert abs(x - centre) <= 25 and abs(y - centre) <= 25


def test_unknown_scenario_names_the_known_ones():
    """A typo is a ConfigError listing every scenario."""
    with pytest.raises(ConfigError, match=r"unknown scenario 'papr' \(known: .*contested.*\)"):
        resolve_sections([], scenario='papr')
    with pytest.raises(ConfigError, match='unknown scenario'):
        parallel_env(scenario='nope')


def test_the_scenario_goes_over_the_files_and_under_set(tmp_path):
    """Layers: defaults < --config files < scenario < --set; a full world.yaml undoes nothing."""
    overlay = tmp_path / 'more.yaml'
    overlay.write_text('/**:\n  ros__parameters:\n    world:\n      num_pairs: 6\n'
                       '      num_uavs: 4\n')
    world = resolve_sections([overlay], scenario='crowded')['world']
    assert (world.num_pairs, world.num_uavs) == (8, 4)
    full = REPO_ROOT / 'ros_ws' / 'src' / 'uav_relay_sim' / 'config' / 'world.yaml'
    assert resolve_sections([full], scenario='crowded')['world'].num_pairs == 8
    assert resolve_sections([overlay], ['world.num_pairs=7'],
                            scenario='crowded')['world'].num_pairs == 7
    base = {'world': {'num_uavs': 4, 'num_pairs': 3}}
    world = resolve_sections([], scenario='crowded', base=base)['world']
    assert (world.num_uavs, world.num_pairs) == (4, 8)


@pytest.mark.parametrize('num_worlds', [1, 64])
@pytest.mark.parametrize('name', REQUIRED)
def test_every_scenario_steps_and_keeps_the_world_invariants(name, num_worlds):
    """B = 1 and B = 64, safe_greedy through an episode end: the world's invariants hold."""
    c = resolve_sections([], [f'world.episode_length={30}'], scenario=name)['world']
    results, _ = rollout(c, 'safe_greedy', num_worlds=num_worlds, steps=45, seed=11)
    check_invariants(c, results)
    assert results[0].observations.shape == (num_worlds, c.num_uavs, c.obs_dim)
    assert np.mean([r.info['throughput_mbps'].mean() for r in results]) > 0


def test_pettingzoo_env_takes_a_scenario_with_keywords_over_it():
    """parallel_env(scenario=...) flies that world; keywords override it."""
    env = parallel_env(scenario='large')
    observations, _ = env.reset(seed=0)
    assert len(observations) == 10 and env.config.area_size_m == 200.0
    env = parallel_env(scenario='crowded', num_uavs=3)
    assert (len(env.possible_agents), env.config.num_pairs) == (3, 8)


def test_convoy_destinations_ride_with_their_sources():
    """Each D_n stays convoy_spacing_m from S_n (less only where the area clips it)."""
    c = config(user_mobility='convoy', convoy_spacing_m=25.0, episode_length=50)
    results, _ = rollout(c, 'random', num_worlds=8, steps=120, seed=5)
    p = c.num_pairs
    moved = 0.0
    for previous, result in zip(results, results[1:]):
        users = result.state[:, 5 * c.num_uavs:].reshape(-1, 2 * p, 3)
        gap = np.linalg.norm(users[:, p:, :2] - users[:, :p, :2], axis=-1)
        assert (gap <= 25.0 + 1e-3).all()
        inside = (users[:, :p, :2] > 25.0).all(axis=-1) & (
            users[:, :p, :2] < c.area_size_m - 25.0).all(axis=-1)
        np.testing.assert_allclose(gap[inside], 25.0, atol=1e-3)
        before = previous.state[:, 5 * c.num_uavs:].reshape(-1, 2 * p, 3)
        moved += np.abs(users[:, p:] - before[:, p:]).sum()
    assert moved > 0  # the destinations move (with their sources)


def test_convoy_batched_equals_independent_and_restores_from_state():
    """Convoy worlds keep the world's determinism: batch = alone, state_dict = future."""
    c = config(user_mobility='convoy')
    batch = RelayWorld(c, 3)
    batch.reset(9)
    alone = RelayWorld(c, 1)
    alone.reset(9, world_ids=[2])
    actions = np.zeros((3, c.num_uavs), dtype=np.int64)
    for _ in range(30):
        step = batch.step(actions)
        single = alone.step(actions[2:])
    np.testing.assert_array_equal(step.state[2:], single.state)
    saved = batch.state_dict()
    expected = batch.step(actions).state
    restored = RelayWorld(c, 3)
    restored.load_state_dict(saved)
    np.testing.assert_array_equal(restored.step(actions).state, expected)


def test_uav_evaluate_flies_a_scenario(tmp_path):
    """uav_evaluate --scenario: the crowded world, every heuristic on the same episodes."""
    out = tmp_path / 'crowded.json'
    result = subprocess.run(
        [sys.executable, '-m', 'uav_bringup.uav_evaluate', '--policy', 'safe_greedy',
         '--scenario', 'crowded', '--episodes', '2', '--worlds', '2', '--json', str(out)],
        capture_output=True, text=True, timeout=120, cwd=REPO_ROOT)
    assert result.returncode == 0, result.stderr
    assert json.loads(out.read_text())['throughput_mbps']['mean'] > 0
    result = subprocess.run(
        [sys.executable, '-m', 'uav_bringup.uav_evaluate', '--policy', 'safe_greedy',
         '--scenario', 'crowdd'], capture_output=True, text=True, timeout=120, cwd=REPO_ROOT)
    assert result.returncode == 2 and "unknown scenario 'crowdd'" in result.stderr


def test_a_world_says_which_scenario_it_is():
    """Each scenario's world is named; the learner's view keeps the name; physics does not."""
    for name in scenario_names():
        world = resolve_sections([], scenario=name)['world']
        assert identify_scenario(world) == name
        relabelled = dataclasses.replace(world, obs_mode='pairs', obs_num_users=10,
                                         credit='relay', w_col=3.0)
        assert identify_scenario(relabelled) == name
    paper = resolve_sections([], scenario='paper')['world']
    assert identify_scenario(dataclasses.replace(paper, jammer_power_w=2 * paper.jammer_power_w)
                             ) == 'custom'


def test_a_misfit_names_every_size_that_differs():
    """A model's sizes against a world: None when they fit, else each difference named."""
    paper = resolve_sections([], scenario='paper')['world']
    large = resolve_sections([], scenario='large')['world']
    assert model_misfit(paper.num_uavs, paper.obs_dim, paper.num_actions, paper) is None
    message = model_misfit(paper.num_uavs, large.obs_dim + 4, paper.num_actions, large)
    assert message.startswith(f'UAVs: {paper.num_uavs} in the model, {large.num_uavs} in the '
                              'world')
    assert f'observation size: {large.obs_dim + 4} in the model, {large.obs_dim}' in message
    assert 'actions' not in message
