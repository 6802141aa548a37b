"""
Faults injected into real missions: a killed agent, a killed trainer, a stop at any moment.

Each test starts the launcher (``uav_swarm``, the process behind ``run_swarm.sh``) on its
own domain and injects the fault into one of its node processes; every node log of the run
is then checked for tracebacks and FATAL lines.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time

from helpers import (alive, assert_clean_logs, assert_no_segment_left, children_of, node_logs,
                     node_pid, patience, REPO_ROOT, ros_environment, wait_for_line)
import pytest

TRAIN = ['--set', 'training.learning_starts=400', '--set', 'learner.batch_size=32',
         '--set', 'swarm.weights_every_updates=25', '--set', 'swarm.action_timeout_s=0.2']


def start(mode_args, run_dir, domain_id):
    """Start the launcher; return the Popen (output piped)."""
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', *map(str, mode_args),
               '--domain-id', str(domain_id), '--run-dir', str(run_dir)]
    return subprocess.Popen(command, env=ros_environment(domain_id), cwd=REPO_ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def finish(launcher, timeout=300):
    """Wait ``patience(timeout)`` for the launcher; return its output (kill it if it hangs)."""
    try:
        output, _ = launcher.communicate(timeout=patience(timeout))
    finally:
        if launcher.poll() is None:
            launcher.kill()
    return output


def test_a_killed_agent_is_respawned_and_flies_the_current_weights(ros_domain, tmp_path):
    """SIGKILL of one agent mid-training: hover meanwhile, one restart, current version."""
    run_dir = tmp_path / 'run'
    launcher = start(['train', '--worlds', 4, '--steps', 1500, *TRAIN], run_dir, ros_domain)
    try:
        agent_log = run_dir / 'logs' / 'agent_2.log'
        assert wait_for_line(agent_log, 'flying weights v2', 120), node_logs(run_dir)
        os.kill(node_pid(run_dir, 'agent_2'), signal.SIGKILL)
    finally:
        output = finish(launcher)
    assert launcher.returncode == 0, output + node_logs(run_dir)
    assert 'agent_2 exited with status -9; starting it again' in output
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['restarts'] == {'agent_2': 1}, summary
    assert summary['ticks'] == 1500
    by_agent = summary['fallbacks_by_agent']
    assert by_agent[2] > 0 and by_agent[2] == max(by_agent), summary
    # After its restart the agent took the current weights at once (transient_local) and
    # its last actions carried a version as new as the other agents' (a push in the last
    # ticks reaches the five agents at slightly different ticks: seen ending 12, 12, 11, 11,
    # 11, so "as new as the oldest of the others", not "the newest").
    lives = agent_log.read_text().split('agent 2 ready')
    assert len(lives) == 3, 'the log should show two starts of agent 2'
    versions = [int(v) for v in re.findall(r'flying weights v(\d+)$', lives[2], re.M)]
    assert versions and versions[0] >= 2, lives[2][-2000:]
    flown = summary['policy_versions']
    assert flown[2] >= min(flown[:2] + flown[3:]) > versions[0], summary
    assert_clean_logs(run_dir)
    # The killed life's shared-memory segment is gone, the rest ended with their nodes.
    # Who removed the killed one is not fixed (assert_no_segment_left): the launcher, or a
    # live peer that had it open first (a fresh clone's CI run: the launcher removed none).
    record = assert_no_segment_left(run_dir, killed=['agent_2'])
    assert summary['shm_segments_removed'] == len(record['removed']), record


def test_a_killed_trainer_resumes_from_its_checkpoint(ros_domain, tmp_path):
    """
    SIGKILL of the trainer mid-training: agents keep flying, the trainer comes back.

    It resumes from the mission's latest checkpoint (written every second of new data
    here), new versions reach every agent, and every tick is accounted for: received and
    learned from, counted as lost (sent while it was down or after its last checkpoint), or
    unreceived (after the last one it got: the mission flew past its end while it was down,
    which 2000 ticks did on a fast machine, ~7 s).
    """
    run_dir = tmp_path / 'run'
    ticks, worlds = 4000, 4
    launcher = start(['train', '--worlds', worlds, '--steps', ticks, *TRAIN,
                      '--set', 'swarm.checkpoint_period_s=1.0'], run_dir, ros_domain)
    try:
        assert wait_for_line(run_dir / 'logs' / 'trainer.log', 'checkpoint', 120), \
            node_logs(run_dir)
        time.sleep(1.0)
        pushed_before = int((run_dir / 'weights.csv').read_text().split()[-1].split(',')[0])
        os.kill(node_pid(run_dir, 'trainer'), signal.SIGKILL)
    finally:
        output = finish(launcher)
    assert launcher.returncode == 0, output + node_logs(run_dir)
    assert 'trainer exited with status -9; starting it again' in output
    log = (run_dir / 'logs' / 'trainer.log').read_text()
    assert re.search(r'starting from .*latest\.pt \(resuming after tick \d+\)', log), log
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['restarts'] == {'trainer': 1} and summary['ticks'] == ticks, summary
    trainer = json.loads((run_dir / 'trainer_summary.json').read_text())
    accounted = trainer['received_ticks'] + trainer['lost_ticks'] + trainer['unreceived_ticks']
    assert accounted == ticks and trainer['received_ticks'] > 0, trainer
    assert trainer['last_tick'] + 1 + trainer['unreceived_ticks'] == ticks, trainer
    # The version sequence went on from the checkpoint, and the new trainer's weights
    # (a newer epoch) reached every agent.
    pushed = [int(line.split(',')[0]) for line in
              (run_dir / 'weights.csv').read_text().splitlines() if line[:1].isdigit()]
    assert pushed[-1] > pushed_before
    for agent in range(5):
        flown = re.findall(r'flying weights v(\d+)$',
                           (run_dir / 'logs' / f'agent_{agent}.log').read_text(), re.M)
        assert int(flown[-1]) > pushed_before, (agent, flown, pushed_before)
    assert (run_dir / 'policy.pt').is_file()
    assert_clean_logs(run_dir)
    assert_no_segment_left(run_dir, killed=['trainer'])


def test_no_respawn_fails_the_run_loudly(ros_domain, tmp_path):
    """With --no-respawn a killed agent ends a train mission at once, named, exit 1."""
    run_dir = tmp_path / 'run'
    launcher = start(['train', '--worlds', 2, '--steps', 100000, '--no-respawn', *TRAIN],
                     run_dir, ros_domain)
    try:
        assert wait_for_line(run_dir / 'logs' / 'sim.log', 'graph connected', 120)
        os.kill(node_pid(run_dir, 'agent_1'), signal.SIGKILL)
    finally:
        output = finish(launcher, timeout=120)
    assert launcher.returncode == 1, output
    assert 'agent_1 exited with status -9;' in output and 'starting it again' not in output
    assert (run_dir / 'FAILED').is_file()
    assert_no_segment_left(run_dir, killed=['agent_1'])


@pytest.mark.parametrize('moment', ['starting', 'flying', 'after_a_death'])
def test_a_stop_at_any_moment_is_clean(ros_domain, tmp_path, moment):
    """
    SIGTERM to the launcher while nodes import, mid-mission, or just after an agent died.

    Exit 130, no process left, a FAILED file, and no traceback or FATAL in any node log.
    """
    run_dir = tmp_path / 'run'
    launcher = start(['train', '--worlds', 2, '--steps', 100000, *TRAIN], run_dir,
                     ros_domain)
    try:
        if moment == 'starting':
            assert wait_for_line(run_dir / 'logs' / 'sim.log', '', 60)  # started, not ready
            time.sleep(0.5)
        else:
            assert wait_for_line(run_dir / 'logs' / 'sim.log', 'graph connected', 120), \
                node_logs(run_dir)
            time.sleep(1.0)
        if moment == 'after_a_death':
            os.kill(node_pid(run_dir, 'agent_3'), signal.SIGKILL)
            time.sleep(0.3)
        children = children_of(launcher.pid)
        launcher.send_signal(signal.SIGTERM)
    finally:
        output = finish(launcher, timeout=120)
    assert launcher.returncode == 130, output
    assert [pid for pid in children if alive(pid)] == []
    assert (run_dir / 'FAILED').is_file()
    assert_clean_logs(run_dir)
    killed = {'starting': None, 'flying': [], 'after_a_death': ['agent_3']}[moment]
    assert_no_segment_left(run_dir, killed=killed)


def test_garbage_on_every_topic_crashes_nothing_and_is_not_kept(processes, ros_domain,
                                                                tmp_path):
    """
    Random CDR, wrong sizes and NaN/inf on every subscribed topic, for a whole train mission.

    No node crashes or logs a traceback; every tick is flown and learned from; each node
    counts what it dropped; the bag holds exactly the mission's own ticks on /transition,
    and metrics.csv only finite values of the mission's nodes.
    """
    from rosbags.highlevel import AnyReader
    from uav_common.bags import typestore
    run_dir, ticks = tmp_path / 'run', 600
    garbage = processes.python('tests/garbage_node.py', 5, domain_id=ros_domain,
                               name='garbage')
    # Under the flood a slow machine connects the graph late: the start-up waits patiently.
    launcher = start(['train', '--worlds', 2, '--steps', ticks, '--record', *TRAIN,
                      '--set', 'swarm.action_timeout_s=5.0',
                      '--set', f'swarm.startup_timeout_s={patience(60):g}'], run_dir, ros_domain)
    output = finish(launcher)
    assert launcher.returncode == 0, output + node_logs(run_dir) + processes.logs()
    assert garbage.poll() is None and wait_for_line(garbage.log_path, 'garbage messages', 5)
    summary = json.loads((run_dir / 'summary.json').read_text())
    trainer = json.loads((run_dir / 'trainer_summary.json').read_text())
    assert summary['ticks'] == ticks and summary['fallbacks'] == 0, summary
    assert all(summary['dropped_messages'][f'/uav_{i}/action']['auth'] > 0 for i in range(5))
    assert min(summary['agent_dropped_messages']) > 0, summary
    assert trainer['received_ticks'] == ticks and trainer['lost_ticks'] == 0, trainer
    assert trainer['dropped_messages']['/transition']['auth'] > 0, trainer
    for agent in range(5):
        log = (run_dir / 'logs' / f'agent_{agent}.log').read_text()
        # The garbage fails its tag before anything else is read.
        assert f'dropped a message on /uav_{agent}/observation (auth' in log
        assert log.count('dropped a message on') < 40  # the first few, not every one
    recorder_log = (run_dir / 'logs' / 'recorder.log').read_text()
    assert re.search(r'; [1-9]\d* dropped \(bad tags\)', recorder_log), recorder_log[-2000:]
    with AnyReader([run_dir / 'bag'], default_typestore=typestore()) as reader:
        counts = {}
        for connection in reader.connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
    assert counts['/transition'] == ticks, counts
    rows = (run_dir / 'metrics.csv').read_text().splitlines()[1:]
    assert rows and {r.split(',')[1] for r in rows} <= {'sim', 'trainer', 'recorder'}
    assert not any(v.split(',')[-1] in ('nan', 'inf', '-inf') for v in rows)
    assert_clean_logs(run_dir)


def test_an_incompatible_qos_fails_the_simulator_fast(processes, ros_domain, ros_node):
    """A best-effort writer on /uav_0/action: the simulator names topic and policy, exits 1."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from uav_msgs.msg import Action
    config = REPO_ROOT / 'ros_ws' / 'src' / 'uav_relay_sim' / 'config' / 'world.yaml'
    sim = processes.start([sys.executable, '-m', 'uav_relay_sim.sim_node', '--ros-args',
                           '--params-file', config, '-p', 'mode:=execute'], ros_domain, 'sim')
    node = ros_node('best_effort_agent')
    node.create_publisher(Action, '/uav_0/action',
                          QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    started = time.monotonic()
    deadline = started + 60
    while sim.poll() is None and time.monotonic() < deadline:
        ros_node.executor.spin_once(timeout_sec=0.1)
    assert sim.returncode == 1, processes.logs()
    assert time.monotonic() - started < 30  # not the 60 s startup timeout
    log = sim.log_path.read_text()
    assert 'incompatible QoS on /uav_0/action' in log and 'reliability' in log, log
    assert 'Traceback' not in log


@pytest.fixture
def small_disk(tmp_path):
    """Yield a 3 MiB tmpfs folder (root only: mount); unmounted after."""
    disk = tmp_path / 'disk'
    disk.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=3m', 'tmpfs', str(disk)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {mounted.stderr.strip()}')
    try:
        yield disk
    finally:
        subprocess.run(['umount', '-l', str(disk)], check=False)


def test_a_full_disk_stops_the_recording_not_the_mission(processes, ros_domain, tmp_path,
                                                         small_disk):
    """
    The bag fills a 3 MiB disk: one clear error naming it, and the mission finishes.

    The bag, copied off the full disk, is salvaged by ``uav_bag recover`` from tick 0 on.
    """
    import shutil
    config = REPO_ROOT / 'ros_ws' / 'src' / 'uav_relay_sim' / 'config' / 'world.yaml'
    bag = small_disk / 'bag'
    common = ['--params-file', config, '-p', 'training.total_env_steps:=12000',
              '-p', 'training.num_worlds:=8']
    recorder = processes.start([sys.executable, '-m', 'uav_recorder.recorder_node',
                                '--ros-args', *common, '-p', f'bag:={bag}',
                                '-p', 'split_max_bytes:=1000000'], ros_domain, 'recorder')
    sim = processes.start([sys.executable, '-m', 'uav_relay_sim.sim_node', '--ros-args',
                           *common, '-p', 'mode:=baseline', '-p', 'record:=true',
                           '-p', f'run_dir:={tmp_path / "run"}'], ros_domain, 'sim')
    for i in range(5):
        processes.start([sys.executable, '-m', 'uav_agent.agent_node', '--ros-args',
                         '-r', f'__ns:=/uav_{i}', *common, '-p', f'agent_id:={i}',
                         '-p', 'mode:=baseline', '-p', 'policy:=safe_greedy'],
                        ros_domain, f'agent_{i}')
    assert sim.wait(240) == 0, processes.logs()
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['ticks'] == 1500
    assert recorder.poll() is None, processes.logs()  # it stopped recording, not running
    log = recorder.log_path.read_text()
    assert log.count('stopped: No space left on device') == 1, log
    assert str(bag) in log and 'Traceback' not in log
    processes.stop()
    copy = tmp_path / 'bag'
    shutil.copytree(bag, copy)
    result = subprocess.run([sys.executable, '-m', 'uav_recorder.uav_bag', 'recover',
                             str(copy)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'recovered' in result.stdout
    from rosbags.highlevel import AnyReader
    from uav_common.bags import typestore
    from uav_msgs.msg import Transition
    from rclpy.serialization import deserialize_message
    with AnyReader([copy], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == '/transition']
        ticks = [deserialize_message(bytes(raw), Transition).tick
                 for _, _, raw in reader.messages(connections=connections)]
    assert ticks and ticks == list(range(len(ticks))) and len(ticks) < 1500, ticks[-3:]
