"""
Start and stop a node process the same way in every executable.

``start_node`` initialises rclpy and builds the node; a bad config (or checkpoint, or bag)
prints ``<executable>: error: ...`` and gives None, so ``main`` returns 2 without a
traceback. ``executor_for`` gives the node its executor, or None if a stop came first.
``stop_node`` takes the node out of its executor, destroys it, shuts rclpy down
(idempotently) and then the executor (which is what destroys the DDS participant, and with
it the node's Fast DDS shared memory, under an EventsExecutor). rclpy is imported only when
they are called.
"""

import signal
import sys

from uav_common import fastdds_shm  # at import, not at the stop: see stop_node
from uav_common.params import ConfigError


READY_TEXT = 'node ready'
"""What every node logs once it is built (imports done, topics made)."""
STACKS_SIGNAL = signal.SIGUSR1
"""A node prints every thread's Python stack to its log (stderr) on this signal."""
TEARDOWN_LIMIT_S = 10
"""
How long ``stop_node``'s DDS teardown may take (about 0.1 s normally) before the node ends
itself: faulthandler prints ``Timeout (...)!`` and every thread's stack, then exits 1
(``teardown_hung`` reads that in its log).

With Jazzy's wheels (rclpy 7.1.6, rmw_fastrtps, Fast DDS 2.14) the teardown hung for good in
about one mission in fifty on a 2-core machine, at the stop, when every node leaves at once
(``docs/runs/faults/teardown_hang``): the rcl node's destruction (reached from an agent's
EventsExecutor shutdown, or the monitor's ``destroy_node``) destroys the DDS participant,
whose ``set_listener`` waits for its listener, while Fast DDS's discovery thread, inside
that listener for a peer that was leaving, waits for a lock. The launcher waited out its
30 s and killed it. Everything a node keeps is written before ``stop_node`` (every ``main``
calls it last), so ending it loses nothing.
"""

CANNOT_PROGRESS = 3
"""
The exit status of a node that ended the mission because it cannot progress (an agent with
no valid weights, a simulator whose ticks all fall back). It logs one line with
``CANNOT_PROGRESS_TEXT`` and the reason first; the launcher does not start it again and
ends the mission with that reason (``cannot_progress_reason``).
"""
CANNOT_PROGRESS_TEXT = 'mission cannot progress: '


class CannotProgress(RuntimeError):
    """Raised in a node whose mission cannot progress; the text is the one-line reason."""


def cannot_progress_reason(log_text):
    """Return the reason a node logged for ending its mission ('' if it logged none)."""
    last = log_text.rfind(CANNOT_PROGRESS_TEXT)
    if last < 0:
        return ''
    return log_text[last + len(CANNOT_PROGRESS_TEXT):].split('\n', 1)[0].strip()


def teardown_hung(log_text):
    """Return True if a node's log ends with ``stop_node``'s watchdog firing (faulthandler)."""
    last = log_text.rfind('Timeout (')
    return last >= 0 and 'in stop_node' in log_text[last:]


def start_node(node_class, executable, errors=(ConfigError, ValueError, OSError), args=None,
               **init_options):
    """
    Return ``node_class()`` after ``rclpy.init``, or None after printing a startup error.

    :param executable: the name in the error line (e.g. ``'agent_node'``).
    :param errors: the exception types that mean bad input rather than a bug.
    :param init_options: passed to ``rclpy.init`` (e.g. ``signal_handler_options``).
    """
    import rclpy
    print_stacks_on_faults()
    rclpy.init(args=args, **init_options)
    try:
        node = node_class()
    except errors as error:
        print(f'{executable}: error: {error}', file=sys.stderr)
        rclpy.try_shutdown()
        return None
    except BaseException as error:  # noqa: B902  (a stop while the node is being built)
        if not stopped(error, rclpy.get_default_context()):
            raise
        rclpy.try_shutdown()
        raise SystemExit(0) from None  # stopped before it was ready: nothing to report
    # The launcher reads this line's time as the node's "ready" phase (READY_TEXT).
    node.get_logger().info(READY_TEXT)
    return node


def print_stacks_on_faults():
    """
    Print every thread's Python stack to stderr (a node's log) on a crash or STACKS_SIGNAL.

    A crash in native code (rclpy, Fast DDS) then shows where each thread was instead of
    ending the node without a word, and so does a node that does not stop: the launcher
    sends it STACKS_SIGNAL before it kills it.
    """
    import faulthandler
    faulthandler.enable()
    faulthandler.register(STACKS_SIGNAL, all_threads=True)


def executor_for(node, executor_class):
    """
    Return ``executor_class()`` with ``node`` added, or None if a stop has come.

    A SIGINT/SIGTERM between ``start_node`` and here shuts the context down, and building an
    executor on it raises an RCLError: that is the stop, not a bug. The half-built executor's
    ``__del__`` then fails too (rclpy 7.1.6: ``no attribute '_sigint_gc'``), which Python
    would print as an ignored exception with a traceback; that one is swallowed here.
    """
    hook = sys.unraisablehook

    def quiet(unraisable):
        if getattr(unraisable.object, '__qualname__', '') != 'Executor.__del__':
            hook(unraisable)

    sys.unraisablehook = quiet
    try:
        try:
            executor = executor_class()
            executor.add_node(node)
        except BaseException as error:  # noqa: B902  (a stop, or raised again)
            if not stopped(error, node):
                raise
            executor = None
        if not node.context.ok():  # some executors build on a shut-down context
            executor = None
    finally:  # after the except clause: the half-built executor is gone by now
        sys.unraisablehook = hook
    return executor


def stop_node(node, executor=None):
    """
    Remove ``node`` from ``executor`` (if any), destroy it, shut rclpy and the executor down.

    The executor's shutdown matters: an EventsExecutor keeps the node's entities, and with
    them its DDS participant, alive until it is shut down; a node stopped by a signal then
    ended (the launcher's forked nodes leave by ``os._exit``) without destroying its
    participant, which left its 0.5 MB shared-memory segment in /dev/shm for good.

    Its segments are read first; one still in /dev/shm once everything is down is removed
    here, with a line on stderr (every caller's process ends right after). A fresh clone's
    test run once found the segment of a probe node stopped this way left behind; 11 reruns
    of that test and 10 of its probe by hand left none, so why is not known. The launcher
    would remove such a segment after the node's exit as well, but as a dead node's, and a
    node started without the launcher has nobody to do it. (``fastdds_shm`` is imported with
    this module: a KeyboardInterrupt of the stop's SIGINT can land on any Python line after
    the spin returns, and an import here, many lines of importlib, caught one in
    uav_bench dds's echo process.) The teardown runs under a watchdog: past
    ``TEARDOWN_LIMIT_S`` the process exits 1 with every thread's stack on stderr.
    """
    import faulthandler
    import os

    import rclpy
    segments = fastdds_shm.owned_segments(os.getpid())
    # The teardown can hang for good inside rclpy / Fast DDS (see TEARDOWN_LIMIT_S): past the
    # limit, faulthandler's own thread (it needs no GIL) prints every stack and exits 1.
    faulthandler.dump_traceback_later(TEARDOWN_LIMIT_S, exit=True)
    try:
        if executor is not None:
            executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
        if executor is not None:
            executor.shutdown()
    finally:  # a caller that goes on (a test process) must not be ended later
        faulthandler.cancel_dump_traceback_later()
    left = fastdds_shm.remove_own(segments)
    if left:
        print(f'stop_node: removed Fast DDS segment(s) {", ".join(sorted(left))} that this '
              "process's participant left in /dev/shm", file=sys.stderr, flush=True)


def publish(node, publisher, message):
    """
    Publish ``message``; drop it and return False if a stop already shut ``node`` down.

    A SIGINT/SIGTERM shuts the context down from rclpy's signal handler, possibly between a
    callback's start and its publish: that publish is part of the stop, not an error. Any
    other failure is raised.
    """
    from rclpy._rclpy_pybind11 import RCLError
    try:
        publisher.publish(message)
    except RCLError:
        if node.context.ok():
            raise
        return False
    return True


def stopped(error, node):
    """
    Return True if ``error`` is how a stop (SIGINT/SIGTERM) shows up in a node's main loop.

    That is a KeyboardInterrupt, rclpy's ExternalShutdownException, or any rclpy error
    raised because the context was already shut down (a publish, a graph query or an
    entity being created when the signal came).

    :param node: the node, or its rclpy context.
    """
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import ExternalShutdownException
    if isinstance(error, (KeyboardInterrupt, ExternalShutdownException)):
        return True
    context = getattr(node, 'context', node)
    return isinstance(error, RCLError) and not context.ok()


def spin_until_stopped(node, executor, done=lambda: False):
    """Spin ``executor`` until a stop or ``done()``; swallow a stop's error, raise others."""
    import rclpy
    try:
        while rclpy.ok(context=node.context) and not done():
            # A stop does not wake spin_once, so a stopped node lingers up to this timeout; a
            # shorter one (0.1 s) starved the callbacks under a flood of messages (rclpy
            # 7.1.6's EventsExecutor): tests/test_faults.py's garbage test then stalled.
            executor.spin_once(timeout_sec=1.0)
    except BaseException as error:  # noqa: B902  (KeyboardInterrupt included)
        if not stopped(error, node):
            raise


class QoSWatch:
    """
    Incompatible-QoS events of a node's graph endpoints: logged at once, kept for the node.

    ``reader(name, topic)`` / ``writer(name, topic)`` (``name``: the topic's row in
    ``uav_common.graph``) return the event callbacks to pass to
    ``create_subscription`` / ``create_publisher``; each incompatibility is logged as an
    error naming the topic, the side, the policy and the profile the graph contract
    (``uav_common.graph``) asks for, and appended to ``failures``.
    """

    def __init__(self, node):
        """Watch the endpoints ``node`` creates with these callbacks."""
        self.node = node
        self.failures = []

    def _report(self, name, topic, side, status):
        from uav_common import graph
        policy = getattr(status.last_policy_kind, 'name', str(status.last_policy_kind))
        profile = graph.qos_profile(name, side)
        text = (f"incompatible QoS on {topic}: a peer's {policy.lower()} does not match "
                f"this {side}'s (reliability {profile.reliability.name.lower()}, durability "
                f'{profile.durability.name.lower()}); {status.total_count} peer(s) so far')
        self.failures.append(text)
        self.node.get_logger().error(text)

    def reader(self, name, topic):
        """Return SubscriptionEventCallbacks reporting an incompatible QoS on ``topic``."""
        from rclpy.event_handler import SubscriptionEventCallbacks
        return SubscriptionEventCallbacks(
            incompatible_qos=lambda status: self._report(name, topic, 'reader', status),
            use_default_callbacks=False)

    def writer(self, name, topic):
        """Return PublisherEventCallbacks reporting an incompatible QoS on ``topic``."""
        from rclpy.event_handler import PublisherEventCallbacks
        return PublisherEventCallbacks(
            incompatible_qos=lambda status: self._report(name, topic, 'writer', status),
            use_default_callbacks=False)
