"""
Every shipped configuration trains and flies through the graph; a stuck mission fails.

Each training test runs a short ``uav_swarm train`` of one shipped configuration (the
defaults, the release overlay, every named scenario) and asserts what a user needs of it:
every agent flies the trainer's weights of version 2 or later during the mission and no
action after start-up falls back. Each shipped model flies a short ``execute``. A mission
that cannot progress (agents with no valid weights, agents fallen silent) ends with the
reason on one line and a non-zero exit instead of crawling on.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time

from helpers import node_logs, node_pid, patience, REPO_ROOT, ros_environment, swarm, wait_for_line
import pytest
from uav_common.auth import create_key_file, DropCounter
from uav_common.node_lifecycle import cannot_progress_reason, CANNOT_PROGRESS_TEXT

SRC = REPO_ROOT / 'ros_ws' / 'src'
RELEASE = SRC / 'uav_trainer' / 'config' / 'ctde_release.yaml'
SCENARIOS = sorted(p.stem for p in (SRC / 'uav_relay_sim' / 'config' / 'scenarios').glob(
    '*.yaml'))
CONFIGURATIONS = {'defaults': [], 'ctde_release': ['--config', RELEASE],
                  **{f'scenario_{name}': ['--scenario', name] for name in SCENARIOS}}
# Small enough to fly in seconds, long enough for several weight pushes during the mission.
SHORT_TRAINING = ['--worlds', 4, '--steps', 240, '--set', 'training.learning_starts=64',
                  '--set', 'learner.batch_size=32', '--set', 'swarm.weights_every_updates=5']
MODELS = sorted((REPO_ROOT / 'models').glob('*.pt'))


@pytest.mark.parametrize('name', sorted(CONFIGURATIONS))
def test_every_shipped_configuration_trains_through_the_graph(ros_domain, tmp_path, name):
    """Every agent flies trainer weights v2 or later, and no action falls back."""
    run_dir = tmp_path / 'run'
    # A checkpoint every 0.2 s of wall time, none by env steps before the end: the periodic
    # ones replace latest.pt (each holds the replay), only the last one is kept by its step.
    result = swarm('train', *CONFIGURATIONS[name], *SHORT_TRAINING, '--set',
                   'swarm.checkpoint_period_s=0.2', '--set', 'training.checkpoint_every=10000',
                   domain_id=ros_domain, run_dir=run_dir)
    assert result.returncode == 0, result.stdout + result.stderr + node_logs(run_dir)
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['ticks'] == 240 and summary['fallbacks'] == 0, summary
    assert min(summary['policy_versions']) >= 2, summary['policy_versions']
    assert summary['dropped_messages'] == {} and not any(summary['agent_dropped_messages'])
    for agent in range(len(summary['policy_versions'])):
        log = (run_dir / 'logs' / f'agent_{agent}.log').read_text()
        assert re.search(r'flying weights v2$', log, re.M), log
    trainer_log = (run_dir / 'logs' / 'trainer.log').read_text()
    assert len(re.findall(r'checkpoint \S+/latest\.pt$', trainer_log, re.M)) >= 2, trainer_log
    assert sorted(p.name for p in (run_dir / 'checkpoints').iterdir()) == [
        'latest.pt', f'step_{4 * 240:09d}.pt']


@pytest.mark.parametrize('model', MODELS, ids=[m.stem for m in MODELS])
def test_every_shipped_model_flies_through_the_graph(ros_domain, tmp_path, model):
    """A short execute of each model in models/ (on its own scenario if named after one)."""
    scenario = ['--scenario', model.stem] if model.stem in SCENARIOS else []
    run_dir = tmp_path / 'run'
    result = swarm('execute', '--checkpoint', model, *scenario, '--worlds', 2, '--steps', 30,
                   domain_id=ros_domain, run_dir=run_dir)
    assert result.returncode == 0, result.stdout + result.stderr + node_logs(run_dir)
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['policy'] == 'ctde' and summary['ticks'] == 30
    assert summary['fallbacks'] == 0 and summary['dropped_messages'] == {}


def test_agents_without_valid_weights_end_the_mission(ros_domain, tmp_path):
    """
    A trainer under another key: the agents drop its weights, then end the mission loudly.

    The two halves of the mission run from two launchers, as on two hosts, one of them
    given the wrong key file.
    """
    keys = [create_key_file(tmp_path / f'{name}.key') for name in ('mission', 'other')]
    common = ['train', '--worlds', 2, '--steps', 100000, '--mission-id', 'm1',
              '--set', 'swarm.weights_timeout_s=3', '--domain-id', ros_domain]
    env = ros_environment(ros_domain)
    trainer = subprocess.Popen(
        [sys.executable, '-m', 'uav_bringup.uav_swarm', *map(str, common), '--nodes',
         'trainer', '--key-file', str(keys[1]), '--run-dir', str(tmp_path / 'trainer')],
        env=env, cwd=REPO_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        started = time.monotonic()
        result = subprocess.run(
            [sys.executable, '-m', 'uav_bringup.uav_swarm', *map(str, common), '--nodes',
             'sim,agents,monitor', '--key-file', str(keys[0]), '--run-dir',
             str(tmp_path / 'run')],
            env=env, cwd=REPO_ROOT, capture_output=True, text=True, timeout=patience(120))
        took = time.monotonic() - started
    finally:
        trainer.send_signal(signal.SIGTERM)
        trainer.wait(timeout=60)
    assert result.returncode == 1, result.stdout + result.stderr
    line = [t for t in result.stderr.splitlines() if CANNOT_PROGRESS_TEXT in t]
    assert line, result.stderr
    assert re.search(r'agent_\d: mission cannot progress: no valid weights from the trainer '
                     r'on /uav_\d/policy in 3 s: \d+ received, \d+ dropped \(auth: bad '
                     r'authentication tag', line[0]), line[0]
    assert 'failed: ' in (tmp_path / 'run' / 'FAILED').read_text()
    assert took < patience(60), f'the mission took {took:.0f} s to fail'


def test_silent_agents_end_the_mission(ros_domain, tmp_path):
    """Three of five agents stopped (SIGSTOP): the simulator ends the mission, naming them."""
    run_dir = tmp_path / 'run'
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', 'baseline', 'random',
               '--steps', '1000000', '--domain-id', str(ros_domain), '--run-dir',
               str(run_dir), '--set', 'swarm.stall_timeout_s=3',
               '--set', 'swarm.action_timeout_s=0.2']
    launcher = subprocess.Popen(command, env=ros_environment(ros_domain), cwd=REPO_ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    stopped = []
    try:
        assert wait_for_line(run_dir / 'logs' / 'sim.log', 'graph connected', patience(60))
        for name in ('agent_0', 'agent_2', 'agent_3'):
            stopped.append(node_pid(run_dir, name))
            os.kill(stopped[-1], signal.SIGSTOP)
        assert wait_for_line(run_dir / 'logs' / 'sim.log', CANNOT_PROGRESS_TEXT, patience(30))
    finally:
        for pid in stopped:  # so that the launcher's SIGTERM stops them at once
            os.kill(pid, signal.SIGCONT)
        output, _ = launcher.communicate(timeout=patience(60))
    assert launcher.returncode == 1, output
    assert re.search(r'sim: mission cannot progress: 3 of 5 agents fell back on every tick '
                     r'for \d+ s \(swarm.stall_timeout_s 3\), at tick \d+; no action from '
                     r'uav_0, uav_2, uav_3', output), output


def test_the_reason_is_the_last_line_that_names_one():
    """The launcher reads a node's reason from its log; none logged reads as ''."""
    log = ('[INFO] node ready\n[ERROR] [sim]: mission cannot progress: first\n'
           '[ERROR] [sim]: mission cannot progress: the trainer left\n[INFO] stopped\n')
    assert cannot_progress_reason(log) == 'the trainer left'
    assert cannot_progress_reason('[INFO] node ready\n') == ''


def test_a_drop_counter_describes_a_topic():
    """What an agent says of its weights topic: how many were dropped, the last reason."""
    lines = []
    drops = DropCounter(lines.append)
    assert drops.describe('/uav_0/policy') == 'none dropped'
    drops.drop('/uav_0/policy', 'invalid', 'shape')
    drops.drop('/uav_0/policy', 'auth', 'bad authentication tag')
    assert drops.describe('/uav_0/policy') == '2 dropped (auth: bad authentication tag)'
