"""
Helpers the tests share: patience, a node's environment, the launcher and its run folders.

Test modules import these from here, never from each other (nor from ``conftest``, whose
fixtures pytest hands them).
"""

import json
import os
from pathlib import Path
import re
import subprocess
import sys
import time

from uav_common import fastdds_shm, scheduling
from uav_common.node_lifecycle import teardown_hung
from workspace import REPO_ROOT

# How many times longer than written a whole mission may take before a test calls it hung.
# The figures in the tests are sized on a usual machine; one CI machine ran the suite 6x
# slower than that, and four training missions hit a 300 s limit while still flying.
PATIENCE = float(os.environ.get('UAV_TEST_PATIENCE', '3'))


def patience(seconds):
    """Return how long a test waits for a mission written as taking ``seconds``."""
    return seconds * PATIENCE


def ros_environment(domain_id, **overrides):
    """Return ``os.environ`` for a node process on ``domain_id``, localhost only."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.update(overrides)
    return env


POLICY = REPO_ROOT / 'models' / 'ctde_default.pt'
LAUNCH_TIMEOUT_S = patience(180)


def swarm(*args, domain_id, run_dir, timeout=LAUNCH_TIMEOUT_S):
    """Run the launcher to its end; return the CompletedProcess (output captured)."""
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', *map(str, args),
               '--domain-id', str(domain_id), '--run-dir', str(run_dir)]
    return subprocess.run(command, env=ros_environment(domain_id), cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=timeout)


def node_logs(run_dir):
    """Return every node log of a run folder, for assertion messages."""
    return '\n'.join(f'--- {p.name}\n{p.read_text(errors="replace")[-3000:]}'
                     for p in sorted((Path(run_dir) / 'logs').glob('*.log')))


def node_pid(run_dir, name):
    """Return the pid of node process ``name`` (``agent_2``) from the launcher's list."""
    from uav_bringup.supervisor import node_pids, PIDS_FILE
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        pid = node_pids(run_dir).get(name)
        if pid is not None:
            return pid
        time.sleep(0.1)
    raise AssertionError(f'no node {name!r} in {Path(run_dir) / PIDS_FILE}')


def children_of(pid):
    """Return the pids whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / 'stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid):
    """Return True if ``pid`` exists and is not a zombie."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def wait_for_line(path, text, timeout):
    """Wait until ``text`` appears in the file at ``path``; return True if it did."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors='replace'):
            return True
        time.sleep(0.2)
    return False


def assert_clean_logs(run_dir):
    """No node log of the run holds a Python traceback or a FATAL line."""
    for path in sorted((Path(run_dir) / 'logs').glob('*.log')):
        text = path.read_text(errors='replace')
        assert 'Traceback' not in text, f'{path}:\n{text[-3000:]}'
        assert not re.search(r'\bFATAL\b', text), f'{path}:\n{text[-3000:]}'


def assert_no_segment_left(run_dir, killed=None):
    """
    No segment of the run's node processes (as the launcher read them) is left in /dev/shm.

    :param killed: the nodes killed in the run (SIGKILL), whose segments the launcher must
        have known (read while they ran) and which must be gone; ``[]``: no node may have
        needed removing (each destroyed its own on a stop) but one whose DDS teardown hung
        and that its watchdog ended (``teardown_hung`` in its log). With a kill, who removed the
        killed node's segment is not fixed: a live peer that had it open unlinks it within
        seconds, which on a slow minute (a fresh clone's test run) came before the launcher,
        so that it removed none. And the removed ones may hold more than the killed: once the
        monitor's segment was left as well (a train mission whose agent was killed; the run's
        logs were not kept, and eight later runs removed only the killed agent's), most
        likely such a hung teardown. None: no check of what was removed (a stop while nodes
        were still being built).
    """
    record = json.loads((Path(run_dir) / 'logs' / 'shm_segments.json').read_text())
    for entry in record['segments']:
        assert not (fastdds_shm.SHM_DIR / entry['segment']).exists(), entry
    if killed is not None:
        assert record['segments'], record
        known = {e['node'] for e in record['segments']}
        removed = {e['node'] for e in record['removed']}
        # A node whose DDS teardown hung exits 1 by its watchdog (node_lifecycle's
        # TEARDOWN_LIMIT_S) with its participant's segment still there: the launcher's to remove.
        hung = {name for name in known if teardown_hung(
            (Path(run_dir) / 'logs' / f'{name}.log').read_text(errors='replace'))}
        assert (known >= set(killed) and known >= removed if killed
                else removed <= hung), (record, hung)
    return record


def thread_policies(pid):
    """Return {tid: policy name} of every thread of process ``pid`` (those still there)."""
    policies = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            policies[int(tid)] = scheduling.current(int(tid))
        except ProcessLookupError:
            continue  # a thread that ended meanwhile
    return policies
