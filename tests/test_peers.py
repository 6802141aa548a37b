"""The field's algorithms (BenchMARL) train on our world from uav_train and fly as ours do."""

import csv
import json
import os
import subprocess
import sys
import time
import zipfile

from helpers import node_logs, REPO_ROOT, swarm
import pytest
from uav_common.params import ConfigError
from uav_trainer.peers import ALGORITHMS, apply_peer_sets, CHANGES, latest_checkpoint
from uav_trainer.uav_train import resume_source

# A budget of seconds: two collections of 200 env steps, one evaluation each.
TINY = ['--set', 'training.total_env_steps=400', '--set', 'training.eval_episodes=2',
        '--peer-set', 'experiment.on_policy_collected_frames_per_batch=200',
        '--peer-set', 'experiment.on_policy_n_envs_per_worker=2',
        '--peer-set', 'experiment.on_policy_n_minibatch_iters=1',
        '--peer-set', 'experiment.on_policy_minibatch_size=100',
        '--peer-set', 'experiment.off_policy_collected_frames_per_batch=200',
        '--peer-set', 'experiment.off_policy_n_envs_per_worker=2',
        '--peer-set', 'experiment.off_policy_n_optimizer_steps=2',
        '--peer-set', 'experiment.off_policy_train_batch_size=32',
        '--peer-set', 'experiment.evaluation_interval=200',
        '--peer-set', 'experiment.evaluation_episodes=1']


def uav_train(*args, timeout=600):
    """Run uav_train in a subprocess on one torch thread; return the CompletedProcess."""
    return subprocess.run([sys.executable, '-m', 'uav_trainer.uav_train', *map(str, args)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, 'OMP_NUM_THREADS': '1'})


@pytest.mark.slow  # one BenchMARL experiment each
@pytest.mark.parametrize('algorithm', ALGORITHMS)
def test_each_algorithm_trains_and_its_policy_flies(tmp_path, algorithm):
    """A tiny run: the run folder, an evaluation curve, and an exported policy that flies."""
    run_dir = tmp_path / algorithm
    result = uav_train('--algorithm', algorithm, *TINY, '--run-dir', run_dir)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['algorithm'] == algorithm and summary['env_steps'] == 400
    # The exported MLP computes BenchMARL's actor outputs (float32 rounding apart).
    assert summary['export_max_abs_difference'] < 1e-4
    with open(run_dir / 'metrics.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ['env_steps', 'wall_s', 'team/throughput_mbps',
                             'eval/throughput_mbps', 'eval/episode_reward']
    collected = [float(r['team/throughput_mbps']) for r in rows
                 if r['team/throughput_mbps'] != 'nan']
    greedy = [float(r['eval/throughput_mbps']) for r in rows
              if r['eval/throughput_mbps'] != 'nan']
    assert collected and greedy and all(v > 0 for v in collected + greedy)
    assert int(rows[-1]['env_steps']) == 400
    used = json.loads((run_dir / 'benchmarl.json').read_text())
    assert used['experiment']['gamma'] == 0.95 and used['changes'] == CHANGES
    flown = subprocess.run([sys.executable, '-m', 'uav_bringup.uav_evaluate', '--checkpoint',
                            str(run_dir / 'policy.pt'), '--episodes', '2', '--json',
                            str(tmp_path / 'eval.json')], cwd=REPO_ROOT, capture_output=True,
                           text=True, timeout=300)
    assert flown.returncode == 0, flown.stdout + flown.stderr
    evaluated = json.loads((tmp_path / 'eval.json').read_text())
    assert evaluated['episodes'] == 2 and evaluated['throughput_mbps']['mean'] > 0


@pytest.mark.slow  # two BenchMARL processes, the first killed
def test_a_killed_peer_run_resumes_from_its_last_checkpoint(tmp_path):
    """IQL (its replay buffer in the checkpoint) killed mid-run goes on to its budget."""
    run_dir = tmp_path / 'iql'
    tiny = [a if a != 'training.total_env_steps=400' else 'training.total_env_steps=3000'
            for a in TINY]
    tiny[tiny.index('experiment.evaluation_interval=200')] = 'experiment.evaluation_interval=1000'
    process = subprocess.Popen(
        [sys.executable, '-m', 'uav_trainer.uav_train', '--algorithm', 'iql', *tiny,
         '--run-dir', str(run_dir)], cwd=REPO_ROOT, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL, env={**os.environ, 'OMP_NUM_THREADS': '1'})
    deadline = time.monotonic() + 300
    while latest_checkpoint(run_dir) is None and process.poll() is None:
        assert time.monotonic() < deadline, 'no checkpoint within 300 s'
        time.sleep(0.05)
    process.kill()
    process.wait()
    kept = latest_checkpoint(run_dir)
    assert kept is not None and not (run_dir / 'summary.json').exists(), \
        'the run ended before it could be killed'
    stopped_at = int(kept.stem.rpartition('_')[2])
    assert stopped_at < 3000
    # What it held: refused to start again over it, named; resumed from the folder.
    again = uav_train('--algorithm', 'iql', *tiny, '--run-dir', run_dir, timeout=120)
    assert again.returncode == 2 and f'--resume {run_dir}' in again.stderr
    other = uav_train('--resume', run_dir, '--set', 'world.num_uavs=3', timeout=120)
    assert other.returncode == 2 and 'only --set training.total_env_steps' in other.stderr
    wrong = uav_train('--resume', run_dir, '--algorithm', 'qmix', timeout=120)
    assert wrong.returncode == 2 and 'is a iql run' in wrong.stderr
    resumed = uav_train('--resume', run_dir)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['algorithm'] == 'iql' and summary['env_steps'] == 3000
    with open(run_dir / 'metrics.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    collected = [int(r['env_steps']) for r in rows if r['team/throughput_mbps'] != 'nan']
    assert collected == list(range(200, 3001, 200))  # each collection once, none lost
    walls = [float(r['wall_s']) for r in rows]
    assert walls == sorted(walls) and summary['wall_s'] >= walls[-1]
    assert len(list(run_dir.glob('*/checkpoints/checkpoint_*.pt'))) <= 2
    done = uav_train('--resume', run_dir, timeout=120)
    assert done.returncode == 2 and 'has run its 3000 env steps' in done.stderr


def test_resume_finds_the_newest_whole_peer_checkpoint(tmp_path):
    """A checkpoint cut short is passed over; a run without one says to start again."""
    run_dir = tmp_path / 'run'
    folder = run_dir / 'iql_paper_mlp__0' / 'checkpoints'
    folder.mkdir(parents=True)
    (run_dir / 'benchmarl.json').write_text(json.dumps({'algorithm': 'iql'}))
    with pytest.raises(ConfigError, match='no whole checkpoint yet'):
        resume_source(run_dir)
    for frames in (200, 400, 600):
        with zipfile.ZipFile(folder / f'checkpoint_{frames}.pt', 'w') as archive:
            archive.writestr('data.pkl', b'x' * 1000)
    whole = (folder / 'checkpoint_600.pt').read_bytes()
    (folder / 'checkpoint_600.pt').write_bytes(whole[:len(whole) // 2])  # died writing it
    assert latest_checkpoint(run_dir) == folder / 'checkpoint_400.pt'
    assert resume_source(run_dir) == (run_dir.resolve(), folder.resolve() / 'checkpoint_400.pt',
                                      'iql')
    assert resume_source(folder / 'checkpoint_200.pt')[1:] == (
        folder.resolve() / 'checkpoint_200.pt', 'iql')
    with pytest.raises(ConfigError, match='goes on in its own run folder'):
        resume_source(run_dir, tmp_path / 'elsewhere')
    with pytest.raises(ConfigError, match='no checkpoint'):
        resume_source(tmp_path / 'ctde_run')  # ours, without checkpoints/latest.pt


def test_bad_algorithm_and_keys_are_named(tmp_path):
    """An unknown algorithm lists the known ones; an unknown BenchMARL key names itself."""
    result = uav_train('--algorithm', 'maddpg', '--run-dir', tmp_path / 'x', timeout=120)
    assert result.returncode == 2 and 'known: ctde, mappo' in result.stderr
    assert not (tmp_path / 'x').exists()
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import ExperimentConfig
    experiment, algorithm = ExperimentConfig.get_from_yaml(), MappoConfig.get_from_yaml()
    with pytest.raises(ConfigError, match='no BenchMARL key experiment.lrate'):
        apply_peer_sets(experiment, algorithm, {}, ['experiment.lrate=1'])
    with pytest.raises(ConfigError, match='no BenchMARL key model.x'):
        apply_peer_sets(experiment, algorithm, {}, ['model.x=1'])
    with pytest.raises(ConfigError, match='reward= one of global, individual'):
        apply_peer_sets(experiment, algorithm, {}, ['task.reward=team'])
    task = {}
    apply_peer_sets(experiment, algorithm, task, ['experiment.lr=0.001',
                                                  'algorithm.entropy_coef=0.01',
                                                  'task.reward=individual'])
    assert experiment.lr == 0.001 and algorithm.entropy_coef == 0.01
    assert task == {'reward': 'individual'}


@pytest.mark.slow  # a BenchMARL experiment, then a mission through the ROS graph
def test_a_peer_policy_flies_through_the_graph(ros_domain, tmp_path):
    """The exported actors of IQL fly a mission on the agent nodes: no fallback, no drop."""
    run_dir = tmp_path / 'iql'
    result = uav_train('--algorithm', 'iql', *TINY, '--run-dir', run_dir)
    assert result.returncode == 0, result.stdout + result.stderr
    mission = tmp_path / 'mission'
    flown = swarm('execute', '--checkpoint', run_dir / 'policy.pt', '--worlds', 2, '--steps',
                  30, domain_id=ros_domain, run_dir=mission)
    assert flown.returncode == 0, flown.stdout + flown.stderr + node_logs(mission)
    summary = json.loads((mission / 'summary.json').read_text())
    assert summary['policy'] == 'ctde' and summary['ticks'] == 30
    assert summary['fallbacks'] == 0 and summary['dropped_messages'] == {}
    for agent in range(5):  # the paper's five UAVs, each its own node and its own slice
        log = (mission / 'logs' / f'agent_{agent}.log').read_text()
        assert str(run_dir / 'policy.pt') in log, log
