"""
The Linux scheduling policy of a node's threads (``swarm.scheduling``).

In a lock-step tick the simulator publishes one Observation per UAV, one after another.
Under Linux's default policy each agent that a publish wakes preempts the simulator on its
core, so the simulator finishes publishing only after the agents woken first have run,
and the tick waits for that. An agent under ``SCHED_BATCH`` still runs at once on an idle
core, but does not preempt a running thread when it wakes: the simulator sends every
observation first, then waits while the agents compute. The trainer and the recorder,
woken by every tick's messages too, yield the same way; the simulator, which paces the
tick, keeps the default policy. Nothing else changes (same nice value, same share of the
cores, same results); ``scripts/bench_swarm.py --only sched`` measures the difference side
by side.

A policy set on a thread is inherited by the threads it starts later, so setting every
thread of the process once (Fast DDS's threads included) covers the node's whole life.
Stdlib only.
"""

import os

POLICIES = ('batch', 'normal')


def apply(policy):
    """
    Set every thread of this process to ``policy`` ('batch' or 'normal').

    :returns: the number of threads set; 0 where the platform has no such call (not Linux).
    :raises ValueError: for an unknown policy.
    :raises OSError: if the system refuses (e.g. a sandbox without sched_setscheduler).
    """
    if policy not in POLICIES:
        raise ValueError(f'scheduling policy must be one of {POLICIES}, got {policy!r}')
    if not hasattr(os, 'sched_setscheduler') or not os.path.isdir('/proc/self/task'):
        return 0
    value = os.SCHED_BATCH if policy == 'batch' else os.SCHED_OTHER
    count = 0
    for tid in sorted(int(name) for name in os.listdir('/proc/self/task')):
        try:
            os.sched_setscheduler(tid, value, os.sched_param(0))
        except ProcessLookupError:
            continue  # a thread that ended meanwhile
        count += 1
    return count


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

    The policy is speed, not results, so a refusal (a sandbox without the call) is logged
    as a warning on the node's logger and the node runs under the process default.
    """
    try:
        apply(policy)
    except OSError as error:
        node.get_logger().warning(f'swarm.scheduling {policy!r} refused ({error}); running '
                                  f'under the process default')
    return current()
