"""
The swarm across two hosts: the agents in one network namespace, the rest in another.

Two network namespaces joined by a veth pair stand in for two machines (docs/deployment.md,
"Several hosts"): host A runs the agents, host B the simulator, the trainer and the
monitor, in train mode. Both launchers run with ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` (the
namespaces share ``/dev/shm``: a shared-memory path, Fast DDS's default on one host, would
bypass the veth) and ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``: SPDP multicast crosses the
veth, no static peers are needed. The trainer on B pushes every agent's weights (reliable,
transient_local ``/uav_<i>/policy``) to A while the mission runs, and A answers each tick's
observations with actions. The veth's byte counters must rise by more than DDS discovery
alone sends plus what those weights and actions weigh, so the mission's data really went
over the "wire". The test is skipped only where network namespaces cannot be created (not
root, no ``ip``).
"""

from dataclasses import dataclass
import json
import os
from pathlib import Path
import re
import secrets
import shutil
import signal
import subprocess
import sys
import time

from helpers import patience
import pytest

WORLDS, NUM_UAVS, WEIGHTS_EVERY = 4, 5, 5
# Long enough for weights v2 to reach every agent mid-mission: the simulator never waits
# for learning, and 80 ticks (about 1 s of lock step here) were over before the trainer
# had pushed v2, also with everything on one host. 800 ticks took 5-10 s, v2 was flown
# after 0.5-3.2 s; the trainer then pays one update per tick (13 s here, 100 s on a
# loaded machine) before the sim side exits.
TICKS = 800
# Train: the trainer publishes v1 at start and v2, v3, ... every WEIGHTS_EVERY updates (one
# update per tick once learning_starts env steps are stored: from tick 8 on).
MISSION = ['train', '--worlds', str(WORLDS), '--steps', str(TICKS),
           '--set', 'training.learning_starts=32', '--set', 'learner.batch_size=16',
           '--set', 'training.update_to_data_ratio=0.25',
           '--set', f'swarm.weights_every_updates={WEIGHTS_EVERY}']
MISSION_TIMEOUT_S = patience(300.0)
STOP_TIMEOUT_S = 30.0  # more than the launcher's own 10 s for stopping its nodes
MIN_VERSIONS = 2  # every agent must fly v2 or later: pushed over the veth mid-mission
# What DDS discovery alone moves across the veth in each direction, with margin. Measured
# with this graph idle (the B side complete, A without agent 4, so the simulator never
# starts; the trainer's v1 weights subtracted): A sent 284 kB and received 341 kB within
# 20 s, 370 kB and 395 kB within 40 s (periodic announcements add 3-5 kB/s); the test's
# launchers run 20-30 s (130 s on a loaded machine).
DISCOVERY_BYTES = 500_000
# An Action datagram on the veth: Ethernet 14 + IPv4 20 + UDP 8 + RTPS header 20 +
# INFO_TS 12 + DATA submessage 24 bytes, then the serialized message.
DATAGRAM_OVERHEAD_BYTES = 14 + 20 + 8 + 20 + 12 + 24
DISCOVERY = {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
             'ROS_STATIC_PEERS': ''}


@dataclass
class Host:
    """One network namespace with its end of the veth pair and its address."""

    netns: str
    veth: str
    address: str


def ip(*args, check=True):
    """Run ``ip ARGS``; return the CompletedProcess (text output captured)."""
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check,
                          timeout=30)


def namespace_pids(host):
    """Return the ids of the processes that still run in ``host``'s namespace."""
    result = ip('netns', 'pids', host.netns, check=False)
    return [int(pid) for pid in result.stdout.split()]


def weights_bytes():
    """
    Return the float32 payload of one agent's PolicyWeights message, in bytes.

    Every ``nn.Linear`` of the actor (obs_dim -> actor_hidden... -> num_actions: weight and
    bias) plus the observation normaliser's mean and variance (obs_dim each).
    """
    from uav_common.world_config import WorldConfig
    from uav_common.learner_config import LearnerConfig
    world = WorldConfig()
    assert world.num_uavs == NUM_UAVS, world
    sizes = [world.obs_dim, *LearnerConfig().actor_hidden, world.num_actions]
    values = sum(n_in * n_out + n_out for n_in, n_out in zip(sizes, sizes[1:]))
    return 4 * (values + 2 * world.obs_dim)


def action_bytes():
    """Return the bytes one agent's Action of one tick (WORLDS actions) takes on the veth."""
    from rclpy.serialization import serialize_message
    from uav_msgs.msg import Action
    message = Action(tick=TICKS, agent_id=NUM_UAVS - 1, actions=[0] * WORLDS,
                     policy_version=MIN_VERSIONS, policy_name='ctde')
    return DATAGRAM_OVERHEAD_BYTES + len(serialize_message(message))


def veth_bytes(host):
    """Return ``(rx_bytes, tx_bytes)`` of ``host``'s veth end."""
    link, = json.loads(ip('-n', host.netns, '-s', '-j', 'link', 'show', 'dev', host.veth).stdout)
    stats = link['stats64']
    return stats['rx']['bytes'], stats['tx']['bytes']


@pytest.fixture
def two_hosts():
    """
    Yield two hosts ``(a, b)``: namespaces joined by a veth pair, on a random 10.x.y.0/24.

    Whatever still runs in the namespaces at teardown is killed; the namespaces (and with
    them the veth pair) are always deleted.
    """
    if os.geteuid() != 0:
        pytest.skip(f'network namespaces need root (euid is {os.geteuid()})')
    if shutil.which('ip') is None:
        pytest.skip('network namespaces need the `ip` command (iproute2): not on PATH')
    tag = f'{os.getpid() % 100000}{secrets.token_hex(2)}'
    subnet = f'10.{secrets.randbelow(256)}.{secrets.randbelow(256)}'
    a, b = (Host(f'uav-multihost-{tag}-{side}', f'uv{tag}{side}', f'{subnet}.{i}')
            for i, side in ((1, 'a'), (2, 'b')))
    created = []
    try:
        for host in (a, b):
            result = ip('netns', 'add', host.netns, check=False)
            if result.returncode != 0:
                pytest.skip(f'`ip netns add {host.netns}` failed (rc={result.returncode}): '
                            f'{result.stderr.strip()}')
            created.append(host)
        ip('link', 'add', a.veth, 'type', 'veth', 'peer', 'name', b.veth)
        for host in (a, b):
            ip('link', 'set', host.veth, 'netns', host.netns)
            ip('-n', host.netns, 'addr', 'add', f'{host.address}/24', 'dev', host.veth)
            ip('-n', host.netns, 'link', 'set', 'lo', 'up')
            ip('-n', host.netns, 'link', 'set', host.veth, 'up')
        yield a, b
    finally:
        for host in created:
            for pid in namespace_pids(host):  # only what this test started runs in there
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            ip('netns', 'delete', host.netns, check=False)
        ip('link', 'delete', a.veth, check=False)  # if it never left the root namespace


def launcher(processes, host, domain_id, name, run_dir, nodes, key_file):
    """Start ``uav_swarm`` with ``MISSION`` and ``--nodes NODES`` in ``host``'s namespace."""
    command = ['ip', 'netns', 'exec', host.netns, sys.executable, '-m',
               'uav_bringup.uav_swarm', *MISSION, '--nodes', nodes,
               '--domain-id', str(domain_id), '--run-dir', str(run_dir),
               '--key-file', str(key_file), '--mission-id', 'two-hosts']
    return processes.start(command, domain_id, name, **DISCOVERY)


def flew(log_text, version):
    """Return whether an agent log has a line ending in ``flying weights v<version>``."""
    pattern = re.compile(rf'flying weights v{version}$')
    return any(pattern.search(line) for line in log_text.splitlines())


def node_logs(*run_dirs):
    """Return the tail of every node log of the run folders, for assertion messages."""
    return '\n'.join(f'--- {p}\n{p.read_text(errors="replace")[-3000:]}'
                     for run_dir in run_dirs
                     for p in sorted((Path(run_dir) / 'logs').glob('*.log')))


def test_training_across_two_hosts(two_hosts, ros_domain, processes, tmp_path):
    """
    Train with the agents on host A and the simulator, trainer and monitor on host B.

    Check that the sim side finishes (exit 0 once sim and trainer are done, ``run folder:``
    printed, every tick, no fallback actions), that every agent flew weights v2 or later
    (published by the trainer on B after the mission started), that the agents-only
    launcher kept running until it was stopped and then stopped its agents, and that the
    veth carried the data: A received more than discovery's share plus two versions of
    every agent's weights, and sent more than discovery's share plus every action.
    """
    from uav_common.auth import create_key_file
    a, b = two_hosts
    agents_dir, sim_dir = tmp_path / 'agents', tmp_path / 'sim'
    key_file = create_key_file(tmp_path / 'mission.key')  # "copied" to both hosts
    # A receives at least MIN_VERSIONS versions of every agent's weights; it sends at
    # least one Action datagram per agent and tick.
    min_received = DISCOVERY_BYTES + MIN_VERSIONS * NUM_UAVS * weights_bytes()
    min_sent = DISCOVERY_BYTES + TICKS * NUM_UAVS * action_bytes()
    rx_before, tx_before = veth_bytes(a)
    started = time.monotonic()
    try:
        agents = launcher(processes, a, ros_domain, 'agents', agents_dir, 'agents', key_file)
        sim = launcher(processes, b, ros_domain, 'sim', sim_dir, 'sim,trainer,monitor',
                       key_file)
        try:
            sim.wait(MISSION_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f'the sim side did not finish within {MISSION_TIMEOUT_S:.0f} s\n'
                        + node_logs(sim_dir, agents_dir))
        wall_s = time.monotonic() - started
        rx_after, tx_after = veth_bytes(a)
        assert agents.poll() is None, 'the agents-only launcher exited on its own\n' + \
            node_logs(agents_dir)
    finally:
        processes.stop(timeout=STOP_TIMEOUT_S)
    received, sent = rx_after - rx_before, tx_after - tx_before
    print(f'training over the veth in {wall_s:.1f} s: host A received {received} B '
          f'(at least {min_received}), sent {sent} B (at least {min_sent})')

    assert sim.returncode == 0, sim.log_path.read_text() + node_logs(sim_dir, agents_dir)
    printed = sim.log_path.read_text().splitlines()
    assert printed[-1:] == [f'run folder: {sim_dir}'], printed[-5:]
    summary = json.loads((sim_dir / 'summary.json').read_text())
    assert summary['ticks'] == TICKS, summary
    assert summary['fallbacks'] == 0, summary
    assert summary['authenticated'] and summary['dropped_messages'] == {}, summary
    assert min(summary['policy_versions']) >= MIN_VERSIONS, summary
    trainer_log = (sim_dir / 'logs' / 'trainer.log').read_text()
    assert f'training done: {TICKS * WORLDS} env steps' in trainer_log, trainer_log[-2000:]
    for agent in range(NUM_UAVS):
        log = (agents_dir / 'logs' / f'agent_{agent}.log').read_text(errors='replace')
        assert flew(log, MIN_VERSIONS), f'agent {agent} never flew v{MIN_VERSIONS}:\n{log}'
    assert agents.returncode == 130, agents.log_path.read_text() + node_logs(agents_dir)
    assert namespace_pids(a) == [] and namespace_pids(b) == []
    assert received >= min_received, (received, min_received)
    assert sent >= min_sent, (sent, min_sent)
