"""
The Fast DDS shared-memory segments of the launcher's node processes, removed after them.

On one host Fast DDS carries the graph's data through shared memory: each participant (one
per node process) makes a segment ``/dev/shm/fastrtps_<16 hex digits>`` (0.5 MB) and holds
an exclusive ``flock`` on its ``_el`` file for as long as it is alive. The participant
unlinks both when it is destroyed. When a process ends without that (SIGKILL, an OOM kill,
a crash), a peer participant that has the segment open (it received data from it) finds
the lock free and unlinks both within seconds (tried by hand with two nodes publishing to
each other, one killed); a segment no live peer had open (a node that only subscribes, the
whole graph stopping together) stays in ``/dev/shm``, which is memory, for good. Fast DDS's
``fastdds shm clean`` tool sweeps every unlocked segment of the host, which races with
participants being created by other programs.

Here only segments known to belong to one of this launcher's children are touched: the
launcher reads each child's open ``_el`` file from ``/proc/<pid>/fd`` while it runs
(``owned_segments``), and once the child has exited removes what it left, after checking
that no process still holds the lock (``remove_left_behind``).
"""

import errno
import fcntl
import os
from pathlib import Path
import re

SHM_DIR = Path('/dev/shm')
LOCK_FILE = re.compile(r'^fastrtps_[0-9a-f]{16}_el$')


def owned_segments(pid, shm_dir=SHM_DIR):
    """
    Return the names of the segments in ``shm_dir`` whose lock file process ``pid`` has open.

    Empty before the process has made its participant, or if it is gone (or not readable).
    """
    names = set()
    fd_dir = Path('/proc') / str(pid) / 'fd'
    try:
        entries = os.listdir(fd_dir)
    except OSError:
        return names
    for entry in entries:
        try:
            target = os.readlink(fd_dir / entry)
        except OSError:  # closed meanwhile
            continue
        path = Path(target)
        if path.parent == shm_dir and LOCK_FILE.match(path.name):
            names.add(path.name[:-len('_el')])
    return names


def locked(lock_path):
    """Return True if some process holds ``lock_path`` (a segment's ``_el`` file) locked."""
    try:
        fd = os.open(lock_path, os.O_RDONLY)  # flock needs no write access
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as error:
        if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            return True
        raise
    finally:
        os.close(fd)  # closing drops the lock taken here
    return False


def remove_left_behind(name, shm_dir=SHM_DIR):
    """
    Remove segment ``name`` and its lock file if they exist and nobody holds the lock.

    :return: True if anything was removed (the owner ended without destroying it).
    """
    segment, lock = shm_dir / name, shm_dir / f'{name}_el'
    if locked(lock):
        return False
    removed = False
    for path in (segment, lock):
        try:
            path.unlink()
            removed = True
        except FileNotFoundError:
            pass
    return removed


def remove_own(names, shm_dir=SHM_DIR):
    """
    Remove this process's segments ``names`` (and lock files) still in ``shm_dir``.

    For a process whose participant is destroyed and that is about to end: the lock is its
    own, so it is not checked. Return the names of the segments that were still there.
    """
    left = set()
    for name in names:
        for path in (shm_dir / name, shm_dir / f'{name}_el'):
            try:
                path.unlink()
                left.add(name)
            except OSError:  # gone already, or (another user's entry) not this process's
                pass
    return left
