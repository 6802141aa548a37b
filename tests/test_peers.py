"""The field's algorithms (BenchMARL) train on our world from uav_train and fly as ours do."""

import csv
import json
import os
import subprocess
import sys

from helpers import node_logs, REPO_ROOT, swarm
import pytest
from uav_common.params import ConfigError
from uav_trainer.peers import ALGORITHMS, apply_peer_sets, CHANGES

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
