"""
The authenticated control plane against a real rogue process on the mission's domain.

A train mission runs through the launcher (simulator, five agents, trainer, recorder) while
``tests/rogue_node.py`` forges weights (a valid sha256 digest, a huge version and epoch),
actions for ``/uav_1`` answered at once, transitions with huge ticks and rewards, and
replays weights tagged under the mission's own key for another mission. Everything forged
is dropped and counted; the agents fly the trainer's versions; the trainer learns from the
simulator's ticks only; the key is nowhere in the run folder but its file.
"""

import json
import subprocess
import sys
import time

from helpers import node_logs, patience, REPO_ROOT, ros_environment, wait_for_line
from uav_common.auth import create_key_file, read_key_file

TICKS, WORLDS = 1200, 4


def test_forgeries_are_dropped_counted_and_change_nothing(processes, ros_domain, tmp_path):
    """Forged weights, actions, transitions and cross-mission replays: all rejected."""
    key_file = create_key_file(tmp_path / 'shared' / 'mission.key')
    run_dir = tmp_path / 'run'
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', 'train', '--worlds', WORLDS,
               '--steps', TICKS, '--domain-id', ros_domain, '--run-dir', run_dir,
               '--key-file', key_file, '--mission-id', 'mission-b', '--record',
               '--set', 'training.learning_starts=400', '--set', 'learner.batch_size=32',
               '--set', 'swarm.weights_every_updates=25',
               '--set', 'swarm.action_timeout_s=5.0',
               # Under the flood a slow machine connects the graph late (60 s was too short
               # with the test capped at 0.6 of a core: docs/runs/bench/sched/throttled).
               '--set', f'swarm.startup_timeout_s={patience(60):g}']
    launcher = subprocess.Popen([str(c) for c in command], env=ros_environment(ros_domain),
                                cwd=REPO_ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (run_dir / 'config.yaml').exists():
            assert time.monotonic() < deadline and launcher.poll() is None
            time.sleep(0.1)
        rogue = processes.python('tests/rogue_node.py', run_dir / 'config.yaml',
                                 '--replay-key', key_file, '--other-mission', 'mission-a',
                                 domain_id=ros_domain, name='rogue')
        output, _ = launcher.communicate(timeout=patience(300))
    finally:
        if launcher.poll() is None:
            launcher.kill()
    assert launcher.returncode == 0, output + node_logs(run_dir) + processes.logs()
    assert rogue.poll() is None, processes.logs()  # it forged for the whole mission
    assert wait_for_line(rogue.log_path, 'forged so far', 5)

    summary = json.loads((run_dir / 'summary.json').read_text())
    trainer = json.loads((run_dir / 'trainer_summary.json').read_text())
    assert summary['authenticated'] and trainer['authenticated']
    # Forged actions: dropped on /uav_1/action, never flown: every action the simulator took
    # carried a version the trainer pushed, never the rogue's 10^9. (A flood can still cost
    # the real agent a tick now and then, its action pushed out of the reader's queue: that
    # UAV hovers, counted as a fallback.)
    assert summary['dropped_messages']['/uav_1/action']['auth'] > 0, summary
    assert summary['ticks'] == TICKS
    assert str(10**9) not in summary['version_first_seen'], summary['version_first_seen']
    assert summary['fallbacks'] <= 0.05 * TICKS * WORLDS, summary
    # Forged and replayed weights: each agent rejected them, and flew the trainer's versions.
    assert min(summary['agent_dropped_messages']) > 0, summary
    pushed = [int(line.split(',')[0]) for line in
              (run_dir / 'weights.csv').read_text().splitlines()[1:]]
    assert len(pushed) >= 3
    assert set(summary['policy_versions']) <= set(pushed), (summary, pushed)
    assert {int(v) for v in summary['version_first_seen']} <= set(pushed) | {0}
    assert min(summary['policy_versions']) >= 2
    for agent in range(5):
        log = (run_dir / 'logs' / f'agent_{agent}.log').read_text()
        assert 'flying weights v1000000000' not in log
        assert f'dropped a message on /uav_{agent}/policy (auth' in log
    # Forged transitions: dropped, never learned from; every real tick was.
    assert trainer['dropped_messages']['/transition']['auth'] > 0, trainer
    assert trainer['received_ticks'] == TICKS and trainer['lost_ticks'] == 0, trainer
    assert trainer['env_steps'] == TICKS * WORLDS
    assert 'replay' not in trainer['dropped_messages']['/transition']
    # The key itself is in no file of the run: config, logs, bag, checkpoints, policy.
    secret = read_key_file(key_file)
    assert (run_dir / 'bag').is_dir()
    checked = 0
    for path in run_dir.rglob('*'):
        if path.is_file():
            data = path.read_bytes()
            assert secret not in data and secret.hex().encode() not in data, path
            checked += 1
    assert checked > 10
    assert str(key_file) in (run_dir / 'config.yaml').read_text()  # the path, not the key
