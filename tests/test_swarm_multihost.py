"""
The swarm across two hosts: agents in one network namespace, simulator and monitor in another.

Two network namespaces joined by a veth pair stand in for two machines (docs/ROS_ON_PIP.md,
"Several hosts on one machine"). Both launchers run with ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``
(otherwise Fast DDS uses shared memory across the namespaces and bypasses the veth) and
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``: SPDP multicast crosses the veth, no static peers
are needed. The veth's byte counters show the graph's traffic really went over the "wire".
The test is skipped only where network namespaces cannot be created (not root, no ``ip``).
"""

from dataclasses import dataclass
import json
import os
from pathlib import Path
import secrets
import shutil
import signal
import subprocess
import sys
import time

import pytest

MISSION = ['execute', '--checkpoint', 'models/ctde_default.pt', '--worlds', '2',
           '--steps', '30']
MISSION_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 30.0  # more than the launcher's own 10 s for stopping its nodes
MIN_VETH_BYTES = 50_000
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


def launcher(processes, host, domain_id, name, run_dir, nodes):
    """Start ``uav_swarm`` with ``MISSION`` and ``--nodes NODES`` in ``host``'s namespace."""
    command = ['ip', 'netns', 'exec', host.netns, sys.executable, '-m',
               'uav_trainer.uav_swarm', *MISSION, '--nodes', nodes,
               '--domain-id', str(domain_id), '--run-dir', str(run_dir)]
    return processes.start(command, domain_id, name, **DISCOVERY)


def node_logs(*run_dirs):
    """Return the tail of every node log of the run folders, for assertion messages."""
    return '\n'.join(f'--- {p}\n{p.read_text(errors="replace")[-3000:]}'
                     for run_dir in run_dirs
                     for p in sorted((Path(run_dir) / 'logs').glob('*.log')))


def test_agents_and_simulator_on_two_hosts(two_hosts, ros_domain, processes, tmp_path):
    """
    Fly a mission with the agents on host A and the simulator and monitor on host B.

    Check that the sim side finishes the mission (exit 0, ``run folder:`` printed, 30 ticks,
    no fallback actions), that the agents-only launcher kept running until it was stopped
    and then stopped its agents, and that over 50 kB crossed the veth in each direction.
    """
    a, b = two_hosts
    agents_dir, sim_dir = tmp_path / 'agents', tmp_path / 'sim'
    rx_before, tx_before = veth_bytes(a)
    started = time.monotonic()
    try:
        agents = launcher(processes, a, ros_domain, 'agents', agents_dir, 'agents')
        sim = launcher(processes, b, ros_domain, 'sim', sim_dir, 'sim,monitor')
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
    print(f'mission over the veth in {wall_s:.1f} s: host A received {received} B, '
          f'sent {sent} B')

    assert sim.returncode == 0, sim.log_path.read_text() + node_logs(sim_dir, agents_dir)
    printed = sim.log_path.read_text().splitlines()
    assert printed[-1:] == [f'run folder: {sim_dir}'], printed[-5:]
    summary = json.loads((sim_dir / 'summary.json').read_text())
    assert summary['ticks'] == 30, summary
    assert summary['fallbacks'] == 0, summary
    assert summary['episodes'] >= 0, summary
    assert agents.returncode == 130, agents.log_path.read_text() + node_logs(agents_dir)
    assert namespace_pids(a) == [] and namespace_pids(b) == []
    assert received > MIN_VETH_BYTES and sent > MIN_VETH_BYTES, (received, sent)
