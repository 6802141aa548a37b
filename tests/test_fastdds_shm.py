"""
Fast DDS shared-memory segments: a stopped node's, a killed node's, a live owner's.

A node stopped by a signal destroys its own segment; the launcher removes those a killed
node left, and never one whose owner is alive.
"""

import fcntl
import os
from pathlib import Path
import secrets
import select
import signal
import subprocess
import sys
import time

from helpers import REPO_ROOT, ros_environment
from uav_common import fastdds_shm

# A node as the launcher's forked ones end: spun by the EventsExecutor, stopped by a
# signal, then os._exit (no interpreter teardown that could destroy the participant).
NODE = """
import os, sys
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from uav_common.node_lifecycle import executor_for, spin_until_stopped, start_node, stop_node
from std_msgs.msg import String
node = start_node(lambda: Node('shm_probe'), 'shm_probe')
node.create_subscription(String, 'probe', lambda message: None, 10)
node.create_publisher(String, 'probe', 10).publish(String(data='x'))
executor = executor_for(node, EventsExecutor)
print('spinning', flush=True)
spin_until_stopped(node, executor)
stop_node(node, executor)
os._exit(0)
"""


def fake_segment(shm_dir):
    """Make a segment and its lock file in ``shm_dir``; return the segment's name."""
    name = f'fastrtps_{secrets.token_hex(8)}'
    (shm_dir / name).write_bytes(b'\0' * 64)
    (shm_dir / f'{name}_el').write_bytes(b'')
    return name


def hold_lock(lock_path):
    """Start a process that locks ``lock_path`` as a live participant does; return it."""
    holder = subprocess.Popen(
        [sys.executable, '-c', 'import fcntl, sys, time\n'
         'f = open(sys.argv[1], "ab"); fcntl.flock(f, fcntl.LOCK_EX)\n'
         'print("locked", flush=True); time.sleep(60)', str(lock_path)],
        stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == 'locked'
    return holder


def test_a_segment_whose_owner_lives_is_kept_and_read_as_its(tmp_path):
    name = fake_segment(tmp_path)
    holder = hold_lock(tmp_path / f'{name}_el')
    try:
        assert fastdds_shm.locked(tmp_path / f'{name}_el')
        assert fastdds_shm.owned_segments(holder.pid, shm_dir=tmp_path) == {name}
        assert not fastdds_shm.remove_left_behind(name, shm_dir=tmp_path)
        assert (tmp_path / name).exists() and (tmp_path / f'{name}_el').exists()
    finally:
        holder.kill()
        holder.wait()
    assert fastdds_shm.owned_segments(holder.pid, shm_dir=tmp_path) == set()
    assert fastdds_shm.remove_left_behind(name, shm_dir=tmp_path)
    assert not (tmp_path / name).exists() and not (tmp_path / f'{name}_el').exists()
    assert not fastdds_shm.remove_left_behind(name, shm_dir=tmp_path)  # gone already


def test_a_stopping_process_removes_its_own_segments_even_locked(tmp_path):
    name, other = fake_segment(tmp_path), fake_segment(tmp_path)
    with open(tmp_path / f'{name}_el', 'ab') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # its own lock, as a participant not yet destroyed
        gone = f'fastrtps_{secrets.token_hex(8)}'  # destroyed by its participant already
        assert fastdds_shm.remove_own({name, gone}, shm_dir=tmp_path) == {name}
    assert not (tmp_path / name).exists() and not (tmp_path / f'{name}_el').exists()
    assert (tmp_path / other).exists() and (tmp_path / f'{other}_el').exists()  # not named


def test_only_lock_files_of_segments_count(tmp_path):
    name = fake_segment(tmp_path)
    (tmp_path / 'fastrtps_port7000_el').write_bytes(b'')  # a port's lock, not a segment's
    (tmp_path / 'fastrtps_0123_el').write_bytes(b'')  # too short for a segment name
    names = (f'{name}_el', 'fastrtps_port7000_el', 'fastrtps_0123_el', name)
    files = [open(tmp_path / n, 'ab') for n in names]
    try:
        fcntl.flock(files[0], fcntl.LOCK_EX)
        assert fastdds_shm.owned_segments(os.getpid(), shm_dir=tmp_path) == {name}
    finally:
        for f in files:
            f.close()


def test_a_node_stopped_by_a_signal_destroys_its_segment(ros_domain, tmp_path):
    """
    The EventsExecutor kept the participant alive past the stop: its segment stayed.

    ``stop_node`` shuts the executor down, so the node's segment is gone after os._exit.
    """
    log = tmp_path / 'probe.log'
    with open(log, 'wb') as errors:
        probe = subprocess.Popen([sys.executable, '-c', NODE], env=ros_environment(ros_domain),
                                 cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=errors,
                                 text=True)
    try:
        ready, _, _ = select.select([probe.stdout], [], [], 60)
        assert ready and probe.stdout.readline().strip() == 'spinning', log.read_text()
        segments = fastdds_shm.owned_segments(probe.pid)
        assert len(segments) == 1, segments
        probe.send_signal(signal.SIGTERM)
        probe.wait(timeout=30)
    finally:
        if probe.poll() is None:
            probe.kill()
            probe.wait()
    output = log.read_text()
    assert probe.returncode == 0, output
    left = [name for name in segments if (Path('/dev/shm') / name).exists()]
    assert left == [], f'{left} left in /dev/shm by a stopped node'


def test_a_process_without_a_participant_or_gone_owns_no_segment():
    """Reading ``/proc`` of a process with no Fast DDS participant, or of no process, is safe."""
    assert fastdds_shm.owned_segments(2 ** 22 + 12345) == set()  # no such pid
    child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)'])
    try:
        time.sleep(0.1)
        assert fastdds_shm.owned_segments(child.pid) == set()
    finally:
        child.kill()
        child.wait()
