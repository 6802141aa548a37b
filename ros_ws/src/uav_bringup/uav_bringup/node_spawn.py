"""
How the launcher starts a node process: a fresh interpreter (exec), or a fork of itself.

``exec`` runs ``python -m <module> --ros-args ...``, what ``ros2 run`` does. ``fork``
(the default of ``uav_swarm``) forks the launcher, which has imported the node's module
already, and calls the module's ``main`` in the child: each node skips its interpreter
start and its imports (numpy, rclpy, the messages; about 0.8 s of CPU each on a 2-core
machine, for six or seven processes at once) and pays only ``rclpy.init`` and its own node.
The child is a process of its own as the exec'ed one is: its own session (a process group
the launcher signals), SIGTERM when the launcher dies, stdin from /dev/null, stdout and
stderr to its log, the node's environment, the default signal handlers, and
``sys.argv = [<module>, '--ros-args', ...]``; its command line in ``ps`` stays the
launcher's, its process name (``ps -o comm``, ``top``) is the node's (``agent_2``), and
the launcher lists every node's pid in ``RUN/logs/pids.json``. rclpy must not be initialised in the
launcher (it never is), and modules that import torch are not pre-imported: a node that
needs torch (the trainer) imports it after the fork.
"""

import contextlib
import ctypes
import ctypes.util
import importlib
import io
import os
import signal
import subprocess
import sys
import time
import traceback

SPAWN_MODES = ('fork', 'exec')
PREIMPORT_SKIP = ('uav_trainer.',)
"""Module prefixes never imported in the launcher (they import torch)."""
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals that stop the launcher (its handlers raise KeyboardInterrupt)."""


@contextlib.contextmanager
def stop_signals_held():
    """
    Hold the stop signals inside the block; one that arrived is delivered when it ends.

    The launcher starts a node and records it inside this block. A stop signal that lands
    during ``os.fork`` runs its handler inside the interpreter's at-fork hooks (logging's
    lock release), which swallow the KeyboardInterrupt ("Exception ignored in
    _releaseLock"): the launcher then flew on, unstoppable (``test_faults``' stop while
    starting, about one run in seven). Held, it arrives after the node is recorded, so the
    stop stops it too. Children unblock the signals at once (``unblock_stop_signals``).
    The mask is this thread's: it holds a signal sent to the process only in a
    single-threaded process, as the launcher is (``fork_call`` needs that anyway).
    """
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def unblock_stop_signals():
    """In a child: take the stop signals again (a fork inherits the launcher's mask)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


def exec_child_setup():
    """``preexec_fn`` of an exec'ed node: die with the launcher, take the stop signals."""
    die_with_parent()
    unblock_stop_signals()


def die_with_parent():
    """In a child: get SIGTERM when the launcher dies, even by SIGKILL."""
    libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def set_process_name(name):
    """Name this process ``name`` (its comm, up to 15 bytes: what ps -o comm, top show)."""
    libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
    libc.prctl(15, name.encode()[:15] + b'\0', 0, 0, 0)  # PR_SET_NAME


def spawn_exec(name, module, ros_args, env, log, show_output):
    """Start ``python -m module --ros-args ...``; return its Popen."""
    command = [sys.executable, '-m', module, '--ros-args', *ros_args]
    process = subprocess.Popen(command, env=env, stdin=subprocess.DEVNULL,
                               stdout=None if show_output else log,
                               stderr=subprocess.STDOUT if not show_output else log,
                               start_new_session=True, preexec_fn=exec_child_setup)
    process.command = command
    return process


class ForkedNode:
    """A node forked from the launcher, with the Popen calls the launcher uses."""

    def __init__(self, pid, command):
        """Watch child ``pid`` (``command``: what an exec'ed node would have run)."""
        self.pid, self.command, self.returncode = pid, command, None

    def poll(self):
        """Return the exit status (negative: the signal that killed it), or None."""
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout=None):
        """Wait for the exit; raise subprocess.TimeoutExpired after ``timeout`` s."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(self.command, timeout)
            time.sleep(0.01)
        return self.returncode


def preimport(module):
    """Import ``module`` in the launcher, so forked children find it loaded."""
    if not module.startswith(PREIMPORT_SKIP):
        importlib.import_module(module)


def fork_call(target, name, command=None):
    """
    Fork a child that runs ``target()`` and exits with its status; return it (ForkedNode).

    The child gets SIGTERM when the launcher dies and the default handlers of SIGTERM and
    SIGHUP (SIGINT raises KeyboardInterrupt, as in a fresh interpreter, which ends it
    quietly with 130); its process name (comm) is ``name``. ``target`` returns the exit
    status (None: 0); any other exception is printed and exits 1. The launcher must be
    single-threaded when it calls this.
    """
    for stream in (sys.stdout, sys.stderr):  # nothing buffered here is written twice
        stream.flush()
    pid = os.fork()
    if pid:
        return ForkedNode(pid, command or [name])
    status = 1
    try:
        die_with_parent()
        for number in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(number, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        unblock_stop_signals()  # forked inside stop_signals_held
        set_process_name(name)
        status = target() or 0
    except SystemExit as error:
        status = error.code if isinstance(error.code, int) else 1
    except KeyboardInterrupt:  # Ctrl-C reaches the whole foreground group: a stop, quietly
        status = 130
    except BaseException:  # noqa: B902  (reported in the child's output, then exit 1)
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # noqa: B902  (a closed log must not hide the status)
                pass
        os._exit(status)


def spawn_fork(name, module, ros_args, env, log, show_output):
    """
    Fork a child that runs ``module.main([module, '--ros-args', *ros_args])``; return it.

    The child's command line stays the launcher's; its process name (comm) is ``name``.
    """
    preimport(module)
    argv = [module, '--ros-args', *ros_args]

    def node():
        _become_node(env, log, show_output, argv)
        return importlib.import_module(module).main(argv)
    return fork_call(node, name, [sys.executable, '-m', *argv])


def _become_node(env, log, show_output, argv):
    """In the child: take the session, files, environment and argv of a node process."""
    os.setsid()
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(log.fileno(), 2)
    if not show_output:
        os.dup2(log.fileno(), 1)
    keep = {0, 1, 2}
    for name in os.listdir('/proc/self/fd'):  # the launcher's other files stay with it
        if int(name) not in keep:
            try:
                os.close(int(name))
            except OSError:
                pass
    sys.stdin = open(0, closefd=False)
    sys.stdout = io.TextIOWrapper(open(1, 'wb', buffering=0, closefd=False),
                                  write_through=True)
    sys.stderr = io.TextIOWrapper(open(2, 'wb', buffering=0, closefd=False),
                                  write_through=True)
    os.environ.clear()
    os.environ.update(env)
    sys.argv = list(argv)
