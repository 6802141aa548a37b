"""In-process training: checkpoints, exact resumption, and the uav_train/uav_evaluate CLIs."""

import csv
import json
import shutil
import subprocess

import numpy as np
import pytest
import torch
from uav_agent.baselines import BASELINES
from uav_common.registry import resolve_sections
from uav_trainer.checkpoint_io import load_checkpoint
from uav_trainer.policy_file import load_actors
from uav_trainer.training import Trainer

pytestmark = pytest.mark.slow

TINY = ['training.total_env_steps=640', 'training.num_worlds=8',
        'training.learning_starts=96', 'training.buffer_size=2000',
        'training.log_every=160', 'training.eval_every=320', 'training.eval_episodes=2',
        'training.checkpoint_every=320', 'learner.batch_size=32',
        'learner.actor_hidden=[16]', 'learner.critic_hidden=[16]',
        'learner.target_update_every=5', 'world.episode_length=20',
        'curriculum.enable_fraction=0.5', 'curriculum.gain=50.0']


def tiny_sections(*extra):
    """Return the real config, shrunk (BenchMARL style) to a budget of seconds."""
    return resolve_sections([], TINY + list(extra))


@pytest.mark.parametrize('extra', [(), ('learner.n_step=3',), ('learner.teacher=safe_greedy',)],
                         ids=['one_step', 'n_step', 'teacher'])
def test_resume_continues_bit_for_bit(tmp_path, extra):
    """Resuming from the mid-run checkpoint ends exactly where the uninterrupted run ends."""
    whole = Trainer(tiny_sections(*extra), tmp_path / 'whole')
    whole.run()
    middle = tmp_path / 'whole' / 'checkpoints' / 'step_000000320.pt'
    assert middle.is_file()
    resumed = Trainer(tiny_sections(*extra), tmp_path / 'resumed')
    resumed.load_checkpoint(middle)
    assert resumed.env_steps == 320
    resumed.run()
    for (name, a), b in zip(whole.learner.state_dict()['actors'].items(),
                            resumed.learner.state_dict()['actors'].values()):
        assert torch.equal(a, b), name
    for a, b in zip(whole.learner.critic.parameters(), resumed.learner.critic.parameters()):
        assert torch.equal(a, b)
    for key, value in whole.replay.storage.items():
        np.testing.assert_array_equal(value, resumed.replay.storage[key])
    assert whole.learner.updates == resumed.learner.updates > 0
    assert whole.curriculum.weights() == resumed.curriculum.weights()


def test_checkpoint_holds_only_tensors_and_plain_values(tmp_path):
    """weights_only=True loads it; a truncated file is a clear error naming it."""
    trainer = Trainer(tiny_sections('training.total_env_steps=160'), tmp_path / 'run')
    trainer.run()
    path = tmp_path / 'run' / 'checkpoints' / 'latest.pt'
    payload = torch.load(path, weights_only=True)
    assert payload['env_steps'] == 160 and payload['format'].startswith('uav-relay-marl/')
    broken = tmp_path / 'broken.pt'
    broken.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(ValueError, match='broken.pt: not a readable checkpoint'):
        load_checkpoint(broken)
    actors, world = load_actors(tmp_path / 'run' / 'policy.pt')
    assert actors.num_agents == 5 and world['episode_length'] == 20


def test_resume_with_other_settings_is_refused(tmp_path):
    """A checkpoint of another world cannot be resumed with this config."""
    Trainer(tiny_sections('training.total_env_steps=160'), tmp_path / 'run').run()
    other = Trainer(tiny_sections('world.move_step_m=3.0'), tmp_path / 'other')
    with pytest.raises(ValueError, match='other world settings .*move_step_m'):
        other.load_checkpoint(tmp_path / 'run' / 'checkpoints' / 'latest.pt')


def test_metrics_are_logged_with_namespaced_keys(tmp_path):
    """metrics.csv rows every log_every steps, losses once learning starts, evals."""
    trainer = Trainer(tiny_sections(), tmp_path / 'run')
    trainer.run()
    with open(tmp_path / 'run' / 'metrics.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert [int(r['env_steps']) for r in rows] == [160, 320, 480, 640]
    assert float(rows[-1]['losses/critic']) >= 0 and rows[-1]['agent_4/q_loss'] != 'nan'
    assert rows[1]['eval/throughput_mbps'] not in ('', 'nan')
    assert float(rows[0]['train/epsilon']) > float(rows[-1]['train/epsilon'])
    assert any((tmp_path / 'run' / 'tensorboard').iterdir())


def run_cli(*args):
    """Run an installed console script."""
    executable = shutil.which(args[0])
    assert executable, f'{args[0]} is not on PATH: source scripts/env.sh'
    return subprocess.run([executable, *args[1:]], capture_output=True, text=True, timeout=600)


def test_uav_train_and_evaluate_checkpoint_smoke(tmp_path):
    """The CLIs as a user runs them: train a tiny budget, evaluate the checkpoint."""
    run = tmp_path / 'run'
    args = ['uav_train', '--run-dir', str(run)]
    for item in TINY:
        args += ['--set', item]
    result = run_cli(*args)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip().splitlines()[-1] == f'run folder: {run}'
    for name in ('config.yaml', 'metrics.csv', 'baselines.json', 'summary.json', 'policy.pt'):
        assert (run / name).is_file(), name
    out = tmp_path / 'eval.json'
    result = run_cli('uav_evaluate', '--checkpoint', str(run / 'checkpoints' / 'latest.pt'),
                     '--episodes', '2', '--seed', '1000', '--json', str(out))
    assert result.returncode == 0, result.stderr[-3000:]
    data = json.loads(out.read_text())
    summary = json.loads((run / 'summary.json').read_text())
    assert data['policy'] == 'ctde' and data['episodes'] == 2
    for key in ('throughput_mbps', 'collision_penalty', 'jammer_distance_m', 'global_reward'):
        assert data[key]['mean'] == pytest.approx(summary[key]['mean'], rel=1e-9)
    again = run_cli('uav_train', '--run-dir', str(run), '--set', 'training.num_worlds=4')
    assert again.returncode == 2 and 'already holds a run' in again.stderr

    plots = run_cli('uav_results', 'plot', str(run), '--out', str(tmp_path / 'figures'))
    assert plots.returncode == 0, plots.stderr
    for name in ('reward_training', 'throughput_training', 'collision_training',
                 'distance_jamming'):
        png = tmp_path / 'figures' / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', name
    table = (tmp_path / 'figures' / 'results.md').read_text()
    assert table.count('\n') == 2 + 1 + len(BASELINES)  # header, ctde, every heuristic
    assert '| ctde |' in table and '| safe_greedy |' in table and '| fixed_pair |' in table


@pytest.mark.parametrize('args, message', [
    (['--set', 'learner.batch_size=0'], 'learner.batch_size: must be >= 1'),
    (['--set', 'learner.batchsize=3'], 'unknown parameter learner.batchsize'),
    (['--set', 'nonsense'], 'expected section.key=value'),
    (['--from-bag', 'no_such_bag', '--set', 'learner.teacher=safe_greedy'],
     'bags carry no teacher labels'),
])
def test_uav_train_bad_config(tmp_path, args, message):
    """A bad value stops uav_train before anything is written, naming the key."""
    result = run_cli('uav_train', '--run-dir', str(tmp_path / 'run'), *args)
    assert result.returncode == 2 and message in result.stderr
    assert not (tmp_path / 'run').exists()


@pytest.mark.parametrize('overrides, expect_terminated', [
    (['world.battery_capacity_j=250.0', 'world.episode_length=20'], True),
    (['world.episode_length=2'], False),
])
def test_replay_stores_terminated_not_truncated(tmp_path, overrides, expect_terminated):
    """Empty batteries are stored as terminated (no bootstrap); time limits are not."""
    sections = tiny_sections('training.learning_starts=100000', *overrides)
    trainer = Trainer(sections, tmp_path / 'run')
    episodes = 0
    for _ in range(6):
        episodes += len(trainer.iterate())
    assert episodes > 0
    stored = trainer.replay.storage['terminated'][:len(trainer.replay)]
    assert stored.any() == expect_terminated
    if expect_terminated:  # 250 J lasts 2-3 steps: every episode ended by an empty battery
        assert stored.sum() == episodes


def test_old_checkpoints_resume_with_the_defaults_of_keys_added_since(tmp_path):
    """A checkpoint written before a config key existed resumes when that key is default."""
    whole = Trainer(tiny_sections(), tmp_path / 'whole')
    whole.run()
    path = tmp_path / 'whole' / 'checkpoints' / 'step_000000320.pt'
    payload = torch.load(path, weights_only=True)
    for key in ('teacher', 'teacher_margin', 'dueling'):  # as if saved before they existed
        del payload['configs']['learner'][key]
    old = tmp_path / 'old.pt'
    torch.save(payload, old)
    resumed = Trainer(tiny_sections(), tmp_path / 'resumed')
    resumed.load_checkpoint(old)
    assert resumed.env_steps == 320
    other = Trainer(tiny_sections('learner.teacher=safe_greedy'), tmp_path / 'other')
    with pytest.raises(ValueError, match='teacher'):
        other.load_checkpoint(old)


def test_a_checkpoint_carries_the_policy_agents_fly_and_a_v2_one_still_loads(tmp_path):
    """v3 carries its actors as a published policy; a v2 file resumes, exports, is named."""
    from uav_agent.policy_format import load_agent_actor, NoPolicy
    from uav_trainer.policy_file import agent_actor, export_policy
    whole = Trainer(tiny_sections(), tmp_path / 'whole')
    whole.run()
    path = tmp_path / 'whole' / 'checkpoints' / 'step_000000320.pt'
    payload = torch.load(path, weights_only=True)
    assert payload['format'] == 'uav-relay-marl/ctde-checkpoint-v3'
    actors, world = load_actors(path)
    assert world == payload['configs']['world']
    obs = np.random.default_rng(0).normal(size=(16, actors.obs_dim)).astype(np.float32) * 9
    for agent in (0, 4):
        flown = load_agent_actor(path, agent)[0]  # what an agent node reads, no torch
        assert np.array_equal(flown.q_values(obs), agent_actor(actors, agent).q_values(obs))
    legacy = {k: v for k, v in payload.items() if k != 'policy'}
    legacy['format'] = 'uav-relay-marl/ctde-checkpoint-v2'  # as written before v3
    old = tmp_path / 'v2.pt'
    torch.save(legacy, old)
    with pytest.raises(NoPolicy, match='ctde-checkpoint-v2 file carries no published policy'):
        load_agent_actor(old, 0)
    old_actors, old_world = load_actors(old)
    assert old_world == world
    for a, b in zip(actors.state_dict().values(), old_actors.state_dict().values()):
        assert torch.equal(a, b)
    export_policy(old, tmp_path / 'exported.pt')
    assert np.array_equal(load_agent_actor(tmp_path / 'exported.pt', 2)[0].q_values(obs),
                          agent_actor(actors, 2).q_values(obs))
    resumed = Trainer(tiny_sections(), tmp_path / 'resumed')
    resumed.load_checkpoint(old)
    assert resumed.env_steps == 320


def test_teacher_labels_are_the_heuristics_actions_at_the_stored_state(tmp_path):
    """learner.teacher: each stored transition carries the heuristic's actions at its s."""
    from uav_common.policy_interface import PolicyView
    trainer = Trainer(tiny_sections('learner.teacher=safe_greedy'), tmp_path / 'run')
    stored = []
    for _ in range(3):
        view = PolicyView(trainer.current.observations, trainer.current.action_mask,
                          trainer.world.snapshot(), trainer.world)
        stored.append(np.asarray(trainer.teacher(view)))
        trainer.iterate()
    worlds = trainer.config.num_worlds
    labels = trainer.replay.storage['teacher_actions'][:3 * worlds]
    np.testing.assert_array_equal(labels, np.concatenate(stored))
    assert (labels % 3 == 2).all()  # safe_greedy flies at the highest of the 3 power levels
