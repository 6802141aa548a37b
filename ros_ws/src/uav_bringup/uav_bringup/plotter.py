"""Each mission's figures (``uav_bringup.mission_plots``), drawn at once or in a child."""

import contextlib
import json
import os
from pathlib import Path
import signal
import sys

from uav_bringup.node_spawn import fork_call, stop_signals_held


def draw_plots(run_dir):
    """Draw a mission's PNGs and GIF (``uav_bringup.mission_plots``); False if it cannot."""
    try:
        from uav_bringup.mission_plots import plot_mission
        plot_mission(run_dir)
    except (OSError, ValueError, KeyError) as error:
        print(f'run_swarm: no plots: {error}', file=sys.stderr, flush=True)
        return False
    return True


class Plotter:
    """
    Draws each mission's figures: at once, or in a forked child while the next one flies.

    The default job flies two missions; drawing the first one's figures (matplotlib's import
    included, about 3 s on two cores) in a child of this single-threaded launcher overlaps
    them with the second mission. The child then stays, matplotlib imported, and draws every
    later mission's figures too (``draw`` sends it the folder through a pipe): the second
    mission's are drawn without a second import (about 1 s on two cores). ``close`` ends the
    pipe and waits for the child (or, after a failure or a stop, ends it), so none outlives
    the launcher.
    """

    def __init__(self):
        """Start with no child."""
        self.children = []
        self.requests = None  # the write end of the drawing child's pipe, while it lives

    def draw(self, run_dir, background=False):
        """Draw ``run_dir``'s figures: by the drawing child if there is one or ``background``."""
        if self.requests is None and background:
            read_end, write_end = os.pipe()
            with stop_signals_held():  # as Swarm.start: a stop must not be lost in the fork
                self.children.append(fork_call(lambda: draw_requests(read_end, write_end),
                                               'plots'))
            os.close(read_end)
            self.requests = os.fdopen(write_end, 'w')
        if self.requests is None:
            draw_plots(run_dir)
            return
        try:
            self.requests.write(json.dumps(str(Path(run_dir).resolve())) + '\n')
            self.requests.flush()
        except BrokenPipeError:  # the child died (its output says why): draw here instead
            with contextlib.suppress(OSError):
                self.requests.close()
            self.requests = None
            draw_plots(run_dir)

    def close(self, finished=True):
        """Wait for every child (``finished``), or SIGTERM them first; reap them all."""
        if self.requests is not None:
            with contextlib.suppress(OSError):  # a child that died: its output says why
                self.requests.close()  # the end of the requests: the child exits when done
            self.requests = None
        for child in self.children:
            if not finished and child.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(child.pid, signal.SIGTERM)
            child.wait()
        self.children = []


def draw_requests(read_end, write_end):
    """In the drawing child: draw the figures of each folder read from the pipe, to its end."""
    os.close(write_end)  # the fork's copy: held here, the pipe would never end
    failed = False
    with os.fdopen(read_end) as requests:
        for line in requests:  # a JSON string a line: a folder's name may hold a newline
            failed |= not draw_plots(Path(json.loads(line)))
    return 1 if failed else 0
