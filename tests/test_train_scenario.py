"""The scenario recipe: seeds trained side by side, a model chosen by its rule, held out."""

import json

import pytest
from uav_tools import uav_train_scenario as train_scenario

pytestmark = pytest.mark.slow  # two tiny training runs in processes of their own

TINY = ['training.total_env_steps=640', 'training.num_worlds=8',
        'training.learning_starts=96', 'training.buffer_size=2000',
        'training.log_every=160', 'training.eval_every=320', 'training.eval_episodes=2',
        'training.checkpoint_every=320', 'learner.batch_size=32',
        'learner.actor_hidden=[16]', 'learner.critic_hidden=[16]']


def test_two_seeds_are_trained_chosen_evaluated_and_released(tmp_path):
    """choice.json follows the rule, heldout covers both seeds, a rerun trains nothing."""
    out, models = tmp_path / 'crowded', tmp_path / 'models'
    models.mkdir()
    argv = ['--scenario', 'crowded', '--seeds', '0', '1', '--out', str(out), '--episodes',
            '2', '--release', '--models', str(models)]
    for item in TINY:
        argv += ['--set', item]
    assert train_scenario.main(argv) == 0
    choice = json.loads((out / 'choice.json').read_text())
    values = {int(s): v for s, v in choice['training_time_throughput_mbps'].items()}
    assert set(values) == {0, 1} and choice['chosen_seed'] == max(values, key=values.get)
    for seed in (0, 1):
        summary = json.loads((out / f'seed_{seed}' / 'summary.json').read_text())
        assert summary['throughput_mbps']['mean'] == values[seed]
    heldout = json.loads((out / 'heldout.json').read_text())
    assert heldout['scenario'] == heldout['trained_scenario'] == 'crowded'
    assert heldout['seeds'] == ['ctde (seed_0)', 'ctde (seed_1)']
    assert heldout['episodes'] == 2 and heldout['best_heuristic']
    chosen = out / f'seed_{choice["chosen_seed"]}'
    assert (models / 'crowded.pt').read_bytes() == (chosen / 'policy.pt').read_bytes()
    assert (models / 'crowded.yaml').read_text() == (chosen / 'config.yaml').read_text()
    # A finished seed is kept: the second call trains nothing and chooses the same.
    stamps = {s: (out / f'seed_{s}' / 'policy.pt').stat().st_mtime_ns for s in (0, 1)}
    assert train_scenario.main(argv) == 0
    assert {s: (out / f'seed_{s}' / 'policy.pt').stat().st_mtime_ns for s in (0, 1)} == stamps
    assert json.loads((out / 'choice.json').read_text()) == choice


def test_an_unknown_scenario_lists_the_known_ones(capsys):
    """Nothing is trained for a name that is not a scenario."""
    with pytest.raises(SystemExit):
        train_scenario.main(['--scenario', 'crowdd'])
    assert "unknown scenario 'crowdd' (known: " in capsys.readouterr().err


def test_the_command_resumes_an_interrupted_seed(tmp_path):
    """A seed with a latest checkpoint resumes; a fresh one gets the recipe and its seed."""
    fresh = train_scenario.command('paper', [], ['learner.n_step=3'], 4, tmp_path / 'a')
    assert fresh[:3] == ['uav_train', '--scenario', 'paper']
    configs = [fresh[i + 1] for i, a in enumerate(fresh) if a == '--config']
    assert [p.rsplit('/', 1)[-1] for p in configs] == ['world.yaml', 'train.yaml',
                                                       'ctde_release.yaml']
    assert 'learner.n_step=3' in fresh and 'training.seed=4' in fresh
    latest = tmp_path / 'b' / 'checkpoints' / 'latest.pt'
    latest.parent.mkdir(parents=True)
    latest.write_bytes(b'')
    assert train_scenario.command('paper', [], [], 4, tmp_path / 'b') == [
        'uav_train', '--resume', str(latest)]


def test_a_scenario_with_tuned_values_gets_them_over_the_recipe(tmp_path, monkeypatch):
    """scenarios/<NAME>.yaml goes after the recipe and before the user's own files."""
    tuned = tmp_path / 'scenarios'
    tuned.mkdir()
    (tuned / 'crowded.yaml').write_text('/**:\n  ros__parameters:\n    learner:\n'
                                        '      n_step: 3\n')
    monkeypatch.setattr(train_scenario, 'TUNED', tuned)
    mine = tmp_path / 'mine.yaml'
    assert train_scenario.recipe('crowded', [mine]) == [
        *train_scenario.RECIPE, tuned / 'crowded.yaml', mine]
    assert train_scenario.recipe('paper', [mine]) == [*train_scenario.RECIPE, mine]
    fresh = train_scenario.command('crowded', [], [], 0, tmp_path / 'run')
    configs = [fresh[i + 1] for i, a in enumerate(fresh) if a == '--config']
    assert configs[-1] == str(tuned / 'crowded.yaml')


def test_every_tuned_overlay_names_a_scenario_and_resolves_over_the_recipe():
    """A tuned file is a known scenario's, and the recipe with it is a valid configuration."""
    from uav_common.registry import resolve_sections
    from uav_common.scenarios import scenario_names
    tuned = sorted(train_scenario.TUNED.glob('*.yaml'))
    assert [p.stem for p in tuned] == ['one_pair_per_uav']
    for path in tuned:
        assert path.stem in scenario_names()
        sections = resolve_sections([str(p) for p in train_scenario.recipe(path.stem, [])],
                                    scenario=path.stem)
        assert sections['world'].obs_pair_order == 'index'
        assert sections['learner'].teacher == 'fixed_pair'
        assert not sections['curriculum'].enabled


def test_a_peer_gets_the_recipe_without_tuned_values_and_resumes(tmp_path, capsys):
    """--algorithm: no scenario overlay; a checkpoint resumes; none moves the seed aside."""
    fresh = train_scenario.command('one_pair_per_uav', [], [], 2, tmp_path / 'a', 'qmix',
                                   ['task.reward=individual'])
    assert fresh[:5] == ['uav_train', '--scenario', 'one_pair_per_uav', '--algorithm', 'qmix']
    configs = [fresh[i + 1] for i, a in enumerate(fresh) if a == '--config']
    assert configs == [str(p) for p in train_scenario.RECIPE]
    assert fresh[fresh.index('--peer-set') + 1] == 'task.reward=individual'
    assert 'training.seed=2' in fresh
    run = tmp_path / 'seed_2'
    (run / 'qmix_x' / 'checkpoints').mkdir(parents=True)
    (run / 'metrics.csv').write_text('env_steps\n6000\n')
    started = train_scenario.command('paper', [], [], 2, run, 'qmix')
    assert started[-2:] == ['--run-dir', str(run)] and not (run / 'metrics.csv').exists()
    assert (tmp_path / 'seed_2.interrupted' / 'metrics.csv').exists()
    assert 'stopped before its first checkpoint' in capsys.readouterr().out
    import zipfile
    (run / 'qmix_x' / 'checkpoints').mkdir(parents=True)
    with zipfile.ZipFile(run / 'qmix_x' / 'checkpoints' / 'checkpoint_6000.pt', 'w') as z:
        z.writestr('data.pkl', b'x')
    assert train_scenario.command('paper', [], [], 2, run, 'qmix') == [
        'uav_train', '--resume', str(run)]


def test_peer_options_are_checked(capsys):
    """An unknown algorithm is listed; --release and --peer-set only where they mean something."""
    for argv, message in ((['--algorithm', 'maddpg'], 'known: ctde, mappo'),
                          (['--algorithm', 'qmix', '--release'], '--release publishes ctde'),
                          (['--peer-set', 'experiment.lr=1'], '--peer-set is for a BenchMARL')):
        with pytest.raises(SystemExit):
            train_scenario.main(['--scenario', 'paper', *argv])
        assert message in capsys.readouterr().err


def test_a_peer_recipe_trains_and_is_held_out(tmp_path):
    """uav_train_scenario --algorithm iql: one tiny seed, its folder, its held-out row."""
    out = tmp_path / 'iql'
    argv = ['--scenario', 'crowded', '--algorithm', 'iql', '--seeds', '3', '--out', str(out),
            '--episodes', '2', '--set', 'training.total_env_steps=400',
            '--set', 'training.eval_episodes=2']
    for item in ('off_policy_collected_frames_per_batch=200', 'off_policy_n_envs_per_worker=2',
                 'off_policy_n_optimizer_steps=2', 'off_policy_train_batch_size=32',
                 'evaluation_interval=200', 'evaluation_episodes=1'):
        argv += ['--peer-set', f'experiment.{item}']
    assert train_scenario.main(argv) == 0
    assert json.loads((out / 'seed_3' / 'summary.json').read_text())['algorithm'] == 'iql'
    heldout = json.loads((out / 'heldout.json').read_text())
    assert heldout['seeds'] == ['iql (seed_3)'] and heldout['scenario'] == 'crowded'
    assert json.loads((out / 'choice.json').read_text())['chosen_seed'] == 3
