"""
The Linux scheduling policy of a node's threads (``swarm.scheduling``).

In a lock-step tick the simulator publishes one Observation per UAV, one after another.
Under Linux's default policy each agent that a publish wakes preempts the simulator on its
core, so the simulator finishes publishing only after the agents woken first have run,
and the tick waits for that. An agent under ``SCHED_BATCH`` still runs at once on an idle
core, but does not preempt a running thread when it wakes: the simulator sends every
observation first, then waits while the agents compute. The trainer and the recorder,
woken by every tick's messages too, yield the same way. The simulator, which paces the
tick, keeps the policy the launcher runs under, and so does the monitor (woken twice a
second). Nothing else changes (same nice value, same share of the cores, same results);
``uav_bench swarm --only sched`` measures the difference side by side.

The default is 'inherit' (every thread as the launcher started it); 'batch' is a choice.
It shortened the tick by about a tenth on an idle two-core machine, but while it was the
default one CI run of the test suite, on a machine several times slower than usual, took
over 70 minutes and timed four training missions out, and with the CPU capped at 0.6 of a
core a flooded training mission took 1.7x as long under it as under SCHED_OTHER (one pair,
``docs/runs/bench/sched/throttled``): with the cores scarce, the simulator waited longer for
one. No default should make a slow machine slower.

A policy set on a thread is inherited by the threads it starts later (and by child
processes), so setting every thread of the process once (Fast DDS's included) covers the
node's whole life.
Stdlib only.
"""

import os

POLICIES = ('batch', 'normal', 'inherit')


def apply(policy):
    """
    Set every thread of this process to ``policy``.

    'batch' is SCHED_BATCH, 'normal' SCHED_OTHER (both replace what the threads had, e.g.
    a policy set with ``chrt``), 'inherit' leaves every thread as it is. The threads are
    read again until a reading finds none left to set, so that a thread started meanwhile
    by one not yet set is not missed.

    :returns: the number of threads set; 0 for 'inherit' or where the platform has no such
        call (not Linux).
    :raises ValueError: for an unknown policy.
    :raises OSError: if the system refuses (e.g. a sandbox without sched_setscheduler).
    """
    if policy not in POLICIES:
        raise ValueError(f'scheduling policy must be one of {POLICIES}, got {policy!r}')
    if (policy == 'inherit' or not hasattr(os, 'sched_setscheduler')
            or not os.path.isdir('/proc/self/task')):
        return 0
    value = os.SCHED_BATCH if policy == 'batch' else os.SCHED_OTHER
    done = set()
    while True:
        todo = {int(name) for name in os.listdir('/proc/self/task')} - done
        if not todo:
            return len(done)
        for tid in sorted(todo):
            try:
                os.sched_setscheduler(tid, value, os.sched_param(0))
            except ProcessLookupError:
                pass  # a thread that ended meanwhile
            done.add(tid)


def current(tid=0):
    """
    Return the policy of thread ``tid`` (0: the calling one).

    A name of POLICIES, the kernel's number for another policy, or 'unsupported' where
    the platform has no such call (not Linux).
    """
    if not hasattr(os, 'sched_getscheduler'):
        return 'unsupported'
    value = os.sched_getscheduler(tid)
    names = {os.SCHED_BATCH: 'batch', os.SCHED_OTHER: 'normal'}
    return names.get(value, value)


def apply_to_node(node, policy):
    """
    Put every thread of ``node``'s process under ``policy``; return the policy now in force.

    The policy is speed, not results, so a refusal (a sandbox without the calls) is logged
    as a warning on the node's logger and the node flies on: threads not yet set keep the
    policy they had. The policy in force is the main thread's ('unknown' if it cannot be
    read).
    """
    try:
        apply(policy)
    except OSError as error:
        node.get_logger().warning(f'swarm.scheduling {policy!r} refused ({error}); threads not '
                                  f'yet set keep the policy they had')
    try:
        return current()
    except OSError:
        return 'unknown'
