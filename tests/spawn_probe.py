"""A stand-in node module for tests/test_node_spawn.py: main(argv) reports what it got."""

import os
import signal
import sys
import time


def stuck_on_the_way_out():
    """Sleep for a minute (the frame the launcher's stacks signal must show)."""
    time.sleep(60)


def main(args=None):
    """Print argv, a variable, the session and the parent; then act as argv's last says."""
    print(f'argv {args} sys.argv {sys.argv}')
    print(f'env {os.environ.get("SPAWN_PROBE")} sid {os.getsid(0)} pid {os.getpid()}')
    sys.stderr.write('to stderr\n')
    last = args[-1]
    if last == 'raise':
        raise RuntimeError('a bug in the node')
    if last == 'sleep':
        time.sleep(60)
    if last == 'stuck_teardown':  # stop_node's DDS teardown hangs: its watchdog ends it
        from uav_common import node_lifecycle
        node_lifecycle.TEARDOWN_LIMIT_S = 1

        class HangingNode:

            def destroy_node(self):
                stuck_on_the_way_out()
        node_lifecycle.stop_node(HangingNode())
        return 0  # not reached: the watchdog exits 1
    if last == 'stuck':  # a node that does not stop: ignores SIGTERM, sleeps in a known frame
        from uav_common.node_lifecycle import print_stacks_on_faults
        print_stacks_on_faults()
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        print('stuck', flush=True)
        stuck_on_the_way_out()
    if last == 'mask':  # which of the stop signals this process has blocked
        stop = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
        blocked = sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, []) if s in stop)
        print(f'blocked {blocked}')
        return 4 if blocked else 0
    return int(last)


if __name__ == '__main__':
    sys.exit(main(sys.argv))
