"""
The launcher's supervisor: start a run's node processes, watch them, respawn, stop them.

``Swarm`` starts each node (``uav_bringup.node_spawn``: a fork or a fresh interpreter), its
log in ``RUN/logs/<node>.log`` and its pid in ``RUN/logs/pids.json``; ``watch`` waits for
the simulator and the trainer to finish and starts a dead agent or trainer again after a
back-off; ``Swarm.stop`` ends every process group (SIGTERM, then SIGKILL) and removes the
Fast DDS shared memory a killed node left (``uav_common.fastdds_shm``).
"""

import contextlib
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from uav_bringup.node_spawn import spawn_exec, spawn_fork, stop_signals_held
from uav_common import fastdds_shm
from uav_common.node_lifecycle import (CANNOT_PROGRESS, cannot_progress_reason,
                                       CANNOT_PROGRESS_TEXT, STACKS_SIGNAL, teardown_hung,
                                       TEARDOWN_LIMIT_S)

STOP_TIMEOUT_S = 30.0  # a trainer saving a big replay on its way out needs time
STACKS_WAIT_S = 0.5  # for a node's stacks (STACKS_SIGNAL) to reach its log before SIGKILL
WATCH_PERIOD_S = 0.05  # how often the launcher looks for exited nodes (a finished sim)
BACKOFF_S = (0.5, 8.0)  # first wait before a restart, and the longest


class RunFailed(RuntimeError):
    """A node died or the run could not start; the message says which and why."""


PIDS_FILE = Path('logs') / 'pids.json'
SHM_FILE = Path('logs') / 'shm_segments.json'


def node_pids(run_dir):
    """Return ``{node name: pid}`` of a run's node processes (the latest of a restarted one)."""
    path = Path(run_dir) / PIDS_FILE
    return json.loads(path.read_text()) if path.exists() else {}


class Swarm:
    """The processes of one run: started, watched, stopped together."""

    def __init__(self, run_dir, env, spawn='fork'):
        """Keep logs under ``run_dir/logs``; start processes with ``env``, by ``spawn``."""
        self.run_dir = Path(run_dir)
        self.env = env
        self.spawn = {'fork': spawn_fork, 'exec': spawn_exec}[spawn]
        self.processes = {}
        # Fast DDS shared-memory segments ({node, pid, segment}) of every life of a node,
        # and those a dead one left behind that were removed here (fastdds_shm).
        self.segments, self.removed_segments = [], []
        self.exits = {}  # name -> exit status of its last life at the stop (< 0: a signal)
        self.teardown_hung = []  # names whose DDS teardown hung (they exited 1: finished)
        self._hung_pids = set()  # their processes
        self._unseen = {}  # pid -> name: started, its segment not read yet
        (self.run_dir / 'logs').mkdir(parents=True, exist_ok=True)

    def start(self, name, module, ros_args, show_output=False):
        """Start node process ``name``: ``module`` with ``--ros-args ...`` (node_spawn)."""
        # A restarted node appends to the log of its previous life.
        previous = self.processes.get(name)
        if previous is not None:
            previous.log.close()
        log = open(self.run_dir / 'logs' / f'{name}.log', 'ab' if previous else 'wb')
        with stop_signals_held():  # a stop now arrives once the node is recorded
            process = self.spawn(name, module, ros_args, self.env, log, show_output)
            process.log = log
            self.processes[name] = process
            self._unseen[process.pid] = name
        pids = self.run_dir / PIDS_FILE  # which process is which node
        pids.with_suffix('.tmp').write_text(json.dumps(
            {n: p.pid for n, p in self.processes.items()}, indent=2) + '\n')
        pids.with_suffix('.tmp').replace(pids)
        return process

    def log_tail(self, name, lines=15):
        """Return the last lines of a node's log."""
        path = self.run_dir / 'logs' / f'{name}.log'
        text = path.read_text(errors='replace') if path.exists() else ''
        return '\n'.join(text.splitlines()[-lines:])

    def died(self, allowed_exits=()):
        """Return ``{name: status}`` of the exited processes (but finished ``allowed_exits``)."""
        return {name: process.returncode for name, process in self.processes.items()
                if process.poll() is not None
                and not (name in allowed_exits and self.finished(name))}

    def finished(self, name):
        """
        Return True if node ``name`` exited 0, or 1 because its DDS teardown hung.

        A node whose teardown hangs ends itself with 1 (``node_lifecycle.TEARDOWN_LIMIT_S``),
        after everything it keeps was written: its work is done. It is named once, on stderr
        and in ``teardown_hung``.
        """
        process = self.processes[name]
        status = process.poll()
        if status == 1 and process.pid not in self._hung_pids and teardown_hung(
                self.log_tail(name, lines=200)):
            self._hung_pids.add(process.pid)
            self.teardown_hung.append(name)
            print(f'run_swarm: {name} ended itself (exit 1) after its DDS teardown hung for '
                  f'{TEARDOWN_LIMIT_S} s (rclpy / Fast DDS; everything it keeps was written '
                  "before; its threads' stacks are at the end of its log)", file=sys.stderr,
                  flush=True)
        return status == 0 or process.pid in self._hung_pids

    def note_segments(self):
        """Read which shared-memory segment each running node made (once per process)."""
        for pid, name in list(self._unseen.items()):
            process = self.processes[name]
            if process.pid != pid or process.poll() is not None:
                del self._unseen[pid]  # gone before it was read: the pid may be another's
                continue
            owned = fastdds_shm.owned_segments(pid)  # alive and unreaped: the pid is its own
            self.segments += [{'node': name, 'pid': pid, 'segment': segment}
                              for segment in sorted(owned)]
            if owned:
                del self._unseen[pid]

    def remove_left_segments(self):
        """Remove the segments of exited nodes that they left (SIGKILL); write the record."""
        for entry in self.segments:
            process = self.processes[entry['node']]
            exited = process.pid != entry['pid'] or process.poll() is not None
            if not exited or entry in self.removed_segments:
                continue
            try:
                if fastdds_shm.remove_left_behind(entry['segment']):
                    self.removed_segments.append(entry)
            except OSError as error:  # one unreadable segment must not stop the others
                print(f'run_swarm: could not remove {entry["node"]}\'s shared-memory '
                      f'segment {entry["segment"]}: {error}', file=sys.stderr, flush=True)
        path = self.run_dir / SHM_FILE
        path.with_suffix('.tmp').write_text(json.dumps(
            {'segments': self.segments, 'removed': self.removed_segments,
             'exits': self.exits}, indent=2) + '\n')
        path.with_suffix('.tmp').replace(path)

    def failure(self, name, status, why=''):
        """Return the RunFailed of a dead node: its status and its log's tail."""
        return RunFailed(f'{name} exited with status {status}{why}; last lines of '
                         f'{self.run_dir / "logs" / (name + ".log")}:\n{self.log_tail(name)}')

    def stop(self, names=None):
        """SIGTERM the named (default: all) process groups; SIGKILL what is left after 30 s."""
        chosen = {n: p for n, p in self.processes.items() if names is None or n in names}
        # A second Ctrl-C or SIGTERM must not cut the stop short and leave orphans.
        handlers = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT,
                                                                  signal.SIGTERM)}
        try:
            self._stop(chosen)
        finally:
            for number, handler in handlers.items():
                signal.signal(number, handler)

    def _stop(self, chosen):
        self.note_segments()
        for process in chosen.values():
            if process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGTERM)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for name, process in chosen.items():
            try:
                process.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                print(f'run_swarm: {name} did not stop within {STOP_TIMEOUT_S:.0f} s of SIGTERM;'
                      " killing it (its threads' stacks are at the end of its log, if it got"
                      ' as far as start_node)', file=sys.stderr, flush=True)
                with contextlib.suppress(ProcessLookupError):
                    os.kill(process.pid, STACKS_SIGNAL)  # faulthandler prints, it goes on
                    time.sleep(STACKS_WAIT_S)
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait()
            process.log.close()
            self.exits[name] = process.returncode
            self.finished(name)  # names a hung teardown
        self.remove_left_segments()


def respawn_arguments(name, ros_args, run_dir, mission_over):
    """
    Return the ros args of a node started again: a trainer resumes this mission.

    A trainer goes on from the run's ``checkpoints/latest.pt`` (``resume``) when there is
    one, else from what it started from; after the simulator has finished it only pays
    what it owes and writes its results (``mission_over``).
    """
    if name != 'trainer':
        return ros_args
    latest = run_dir / 'checkpoints' / 'latest.pt'
    arguments = []
    pairs = iter(ros_args)
    for argument in pairs:
        if argument == '-p':
            value = next(pairs)
            if latest.exists() and value.startswith('checkpoint:='):
                continue
            arguments += [argument, value]
        else:
            arguments.append(argument)
    if latest.exists():
        arguments += ['-p', f'checkpoint:={latest}', '-p', 'resume:=true']
    if mission_over:
        arguments += ['-p', 'mission_over:=true']
    return arguments


def watch(swarm, nodes, respawn):
    """
    Wait until the simulator and the trainer (if started here) finished; restart the dead.

    An agent or the trainer that dies is started again after a back-off, up to ``respawn``
    times each; any other death, or one more, raises RunFailed.

    :return: ``{name: restarts}`` of the nodes started again.
    """
    finishing = {'sim', 'trainer'} & set(nodes)
    restartable = {n for n in nodes if n.startswith('agent_') or n == 'trainer'}
    restarts, due = {}, {}
    while True:
        swarm.note_segments()
        for name, status in swarm.died(allowed_exits=finishing).items():
            if name in due:
                continue
            used = restarts.get(name, 0)
            if status == CANNOT_PROGRESS:  # started again, it would wait the same way
                raise RunFailed(f'{name}: {CANNOT_PROGRESS_TEXT}'
                                f'{cannot_progress_reason(swarm.log_tail(name, 200))} '
                                f'(its log: {swarm.run_dir / "logs" / (name + ".log")})')
            if name not in restartable or used >= respawn:
                raise swarm.failure(name, status, f' after {used} restarts' if used else '')
            wait = min(BACKOFF_S[0] * 2 ** used, BACKOFF_S[1])
            restarts[name] = used + 1
            print(f'run_swarm: {name} exited with status {status}; starting it again in '
                  f'{wait:.1f} s (restart {used + 1} of {respawn})', flush=True)
            due[name] = time.monotonic() + wait
            swarm.remove_left_segments()  # a respawn loop must not pile them up
        for name in [n for n, at in due.items() if at <= time.monotonic()]:
            del due[name]
            module, ros_args = nodes[name]
            over = 'sim' in nodes and swarm.finished('sim')
            swarm.start(name, module, respawn_arguments(name, ros_args, swarm.run_dir, over))
        done = [n for n in finishing if swarm.finished(n)]
        if finishing and len(done) == len(finishing) and not due:
            return restarts
        time.sleep(WATCH_PERIOD_S)
