"""
What the nodes act on is authenticated: strangers spoofing, replaying and fuzzing inputs.

Each test flies a deterministic mission (``execute`` of ``models/ctde_default.pt``, or
``baseline safe_greedy``, whose heuristic agents read ``/world_state``; 4 worlds, seed 7,
recorded) beside ``tests/stranger_node.py`` and checks that its metrics and trajectories
are bit-identical to the same mission flown without the stranger, that nothing was flown
that the simulator did not send (no fallback, no action that names another observation)
and that the rejected messages were counted by reason.
"""

import json
import subprocess
import sys
import time

import domain_coordinator
from helpers import (assert_clean_logs, node_logs, node_pid, patience, POLICY, REPO_ROOT,
                     ros_environment, wait_for_line)
import numpy as np
import pytest
from uav_relay_sim.episode_metrics import METRIC_KEYS

pytestmark = pytest.mark.graph
TICKS, WORLDS, SEED = 1500, 4, 7
MISSIONS = {'execute': ['execute', '--checkpoint', POLICY],
            'baseline': ['baseline', 'safe_greedy']}


def fly(kind, run_dir, domain_id, processes=None, attack=None, after='graph connected',
        extra=()):
    """Fly mission ``kind`` (a stranger making ``attack`` beside it); return its results."""
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', *MISSIONS[kind], '--worlds',
               WORLDS, '--steps', TICKS, '--seed', SEED, '--record', '--domain-id', domain_id,
               '--run-dir', run_dir, '--set', 'swarm.action_timeout_s=10.0',
               '--set', f'swarm.startup_timeout_s={patience(60):g}', *extra]
    launcher = subprocess.Popen([str(c) for c in command], env=ros_environment(domain_id),
                                cwd=REPO_ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    stranger, rss = None, {}
    try:
        if attack is not None:
            deadline = time.monotonic() + patience(60)
            while not (run_dir / 'config.yaml').exists():
                assert time.monotonic() < deadline and launcher.poll() is None
                time.sleep(0.05)
            if after:
                assert wait_for_line(run_dir / 'logs' / 'sim.log', after, patience(60))
            stranger = processes.python('tests/stranger_node.py', run_dir / 'config.yaml',
                                        attack, domain_id=domain_id, name=f'stranger_{attack}')
            if attack == 'fuzz':
                rss['before'] = node_rss(run_dir)
                assert set(rss['before']) == set(NODES), rss
                rss['peak'] = peak_rss_until_flood_ends(run_dir, stranger.log_path)
        output, _ = launcher.communicate(timeout=patience(300))
    finally:
        if launcher.poll() is None:
            launcher.kill()
    assert launcher.returncode == 0, output + node_logs(run_dir) + (
        processes.logs() if processes else '')
    if stranger is not None:
        assert stranger.poll() is None, processes.logs()  # it attacked the whole mission
        assert wait_for_line(stranger.log_path, 'sent so far', 5)
    summary = json.loads((run_dir / 'summary.json').read_text())
    with np.load(run_dir / 'mission.npz') as npz:
        arrays = {k: npz[k] for k in npz.files}
    return {'summary': summary, 'arrays': arrays, 'run_dir': run_dir, 'rss': rss,
            'stranger': stranger}


NODES = ('sim', 'recorder', 'monitor', *(f'agent_{i}' for i in range(5)))


def node_rss(run_dir, field='VmRSS', names=NODES):
    """Return ``{node: MiB}`` of ``field`` (``VmRSS`` now, ``VmHWM`` peak) of the live nodes."""
    rss = {}
    for name in names:
        try:
            status = open(f'/proc/{node_pid(run_dir, name)}/status').read()
        except FileNotFoundError:  # the node finished its mission and left
            continue
        if f'{field}:' not in status:  # a zombie, its memory already given back
            continue
        rss[name] = int(status.split(f'{field}:')[1].split()[0]) / 1024
    return rss


def peak_rss_until_flood_ends(run_dir, stranger_log):
    """
    Return each node's peak resident memory (MiB) over the flood, sampled while it lives.

    A fast machine may finish the mission before the flood ends; the nodes then leave and
    their last sample (the peak of their whole life, ``VmHWM``) stands.
    """
    peak, deadline = {}, time.monotonic() + patience(120)
    while not (stranger_log.exists() and 'flood:' in stranger_log.read_text()):
        assert time.monotonic() < deadline, 'the stranger never finished its flood'
        peak.update(node_rss(run_dir, 'VmHWM'))
        time.sleep(0.2)
    peak.update(node_rss(run_dir, 'VmHWM'))
    assert set(peak) == set(NODES), peak
    return peak


@pytest.fixture(scope='module')
def clean(tmp_path_factory):
    """Fly each kind of mission without a stranger; return their results by kind."""
    results = {}
    for kind in MISSIONS:
        with domain_coordinator.domain_id() as domain_id:
            results[kind] = fly(kind, tmp_path_factory.mktemp(f'clean_{kind}') / 'run',
                                domain_id)
        summary = results[kind]['summary']
        assert summary['fallbacks'] == 0 and summary['ticks'] == TICKS, summary
    return results


def assert_flown_as_clean(result, reference):
    """Metrics and trajectories equal the clean mission's; only the simulator's actions."""
    summary, expected = result['summary'], reference['summary']
    assert summary['ticks'] == TICKS and summary['fallbacks'] == 0, summary
    assert summary['episodes'] == expected['episodes']
    for key in METRIC_KEYS:
        assert summary[key] == expected[key], key
    for key, values in reference['arrays'].items():
        np.testing.assert_array_equal(result['arrays'][key], values, err_msg=key)
    assert summary['policy_versions'] == [0] * 5
    for topic, reasons in summary['dropped_messages'].items():
        assert 'observation' not in reasons, (topic, reasons)  # no forged input answered
    assert_clean_logs(result['run_dir'])


def agent_drops(run_dir, topic_name, reason):
    """Return the agents whose log shows a drop on their ``topic_name`` for ``reason``."""
    return [i for i in range(5)
            if f'dropped a message on /uav_{i}/{topic_name} ({reason}'
            in (run_dir / 'logs' / f'agent_{i}.log').read_text()]


def bag_counts(run_dir):
    """Return ``{topic: messages}`` of the run's bag, and the first observation's tick."""
    from rosbags.highlevel import AnyReader
    from uav_common.bags import typestore
    counts, first = {}, None
    with AnyReader([run_dir / 'bag'], default_typestore=typestore()) as reader:
        for connection in reader.connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
        wanted = [c for c in reader.connections if c.topic == '/uav_0/observation']
        for connection, _, data in reader.messages(connections=wanted):
            first = reader.deserialize(data, connection.msgtype).tick
            break
    return counts, first


def test_spoofed_observations_ahead_of_the_tick_are_never_flown(clean, processes,
                                                                ros_domain, tmp_path):
    """The issue's attack: a copy of tick t for t + 1, zeros, one action allowed."""
    result = fly('execute', tmp_path / 'run', ros_domain, processes, 'ahead')
    assert_flown_as_clean(result, clean['execute'])
    summary = result['summary']
    assert min(summary['agent_dropped_messages']) > 0, summary
    assert agent_drops(result['run_dir'], 'observation', 'auth') == list(range(5))


def test_replayed_observations_and_world_states_are_never_flown(clean, processes,
                                                                ros_domain, tmp_path):
    """Genuine observations and world states of earlier ticks, sent again as they were."""
    result = fly('baseline', tmp_path / 'run', ros_domain, processes, 'replay')
    assert_flown_as_clean(result, clean['baseline'])
    assert min(result['summary']['agent_dropped_messages']) > 0, result['summary']
    assert agent_drops(result['run_dir'], 'observation', 'replay') == list(range(5))
    for i in range(5):
        log = (result['run_dir'] / 'logs' / f'agent_{i}.log').read_text()
        assert 'dropped a message on /world_state (replay' in log, log[-2000:]


def test_a_spoofed_recorder_status_starts_nothing(clean, processes, ros_domain, tmp_path):
    """Forged and replayed "every topic matched": dropped; the bag has the mission's start."""
    result = fly('execute', tmp_path / 'run', ros_domain, processes, 'status', after='')
    assert_flown_as_clean(result, clean['execute'])
    drops = result['summary']['dropped_messages']['/recorder/status']
    assert drops.get('auth', 0) > 0, drops
    counts, first = bag_counts(result['run_dir'])
    assert first == 0, first
    assert all(counts[f'/uav_{i}/observation'] == TICKS for i in range(5)), counts


def test_fuzz_and_flood_on_every_topic_change_nothing(clean, processes, ros_domain, tmp_path):
    """
    Every topic of the graph contract: malformed, wrong lengths, out of range, huge, flood.

    No node crashes, memory stays bounded, nothing forged is flown or recorded as the
    mission's, and the mission's metrics equal the clean mission's.
    """
    result = fly('execute', tmp_path / 'run', ros_domain, processes, 'fuzz')
    assert_flown_as_clean(result, clean['execute'])
    summary, rss = result['summary'], result['rss']
    stranger_log = result['stranger'].log_path.read_text()
    flood = stranger_log.split('flood: ')[1].split(' messages')[0]
    assert int(flood) > 0, stranger_log[-2000:]
    for name, before in rss['before'].items():
        assert rss['peak'][name] - before < 100, rss  # MiB
    for i in range(5):
        assert summary['dropped_messages'][f'/uav_{i}/action']['auth'] > 0, summary
    assert min(summary['agent_dropped_messages']) > 0, summary
    counts, first = bag_counts(result['run_dir'])
    assert first == 0 and counts['/transition'] == TICKS, counts
    assert all(counts[f'/uav_{i}/observation'] == TICKS for i in range(5)), counts
    rows = (result['run_dir'] / 'metrics.csv').read_text().splitlines()[1:]
    assert rows and {r.split(',')[1] for r in rows} <= {'sim', 'recorder'}
    assert not any(v.split(',')[-1] in ('nan', 'inf', '-inf') for v in rows)
    print(json.dumps({'flood_messages': int(flood), 'rss_mib': rss,
                      'dropped_messages': summary['dropped_messages'],
                      'agent_dropped_messages': summary['agent_dropped_messages'],
                      'resent_observations': summary['resent_observations']}))
