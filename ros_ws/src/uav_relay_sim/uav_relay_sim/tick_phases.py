"""
Where the simulator's ticks go: the wall and CPU time of each phase of every tick.

A lock-step tick of the simulator is, in order: waiting for and taking the agents' actions
(``actions``), stepping the world and resetting the worlds that ended (``world``),
publishing the next observations (``observations``: the agents compute from here), and the
tick's records and transition (``bookkeeping``). ``lap(phase)`` closes the current phase
of the current tick; ``summary`` gives medians and means per phase, which the simulator
writes into ``summary.json`` (``tick_phases_ms``) and the launcher and
``uav_bench swarm`` print (``format_summary``).

CPU time is the simulator process's (``time.process_time``), all its threads: Fast DDS's
receive and event threads included, so it can exceed the wall time of a phase. Two clock
reads per phase are the whole cost.
"""

import time

import numpy as np

PHASES = ('actions', 'world', 'observations', 'bookkeeping')


class TickPhases:
    """Wall and CPU milliseconds of each phase, per tick, allocated for the whole mission."""

    def __init__(self, ticks):
        """Hold ``ticks`` rows of every phase."""
        # np.full writes every page now (np.zeros's are mapped at the first lap, mid-mission)
        self.wall_ms = np.full((ticks, len(PHASES)), 0.0)
        self.cpu_ms = np.full((ticks, len(PHASES)), 0.0)
        self.column = {phase: index for index, phase in enumerate(PHASES)}
        self.row = 0
        self.start()

    def start(self):
        """Start timing the next phase from now."""
        self._wall, self._cpu = time.perf_counter(), time.process_time()

    def lap(self, phase):
        """Add the time since the previous call, or ``start``, to the current row's phase."""
        wall, cpu = time.perf_counter(), time.process_time()
        column = self.column[phase]
        if self.row < len(self.wall_ms):
            self.wall_ms[self.row, column] += (wall - self._wall) * 1e3
            self.cpu_ms[self.row, column] += (cpu - self._cpu) * 1e3
        self._wall, self._cpu = wall, cpu

    def summary(self, ticks, skip=1):
        """
        Return ``{phase: {wall_ms_p50, wall_ms_mean, cpu_ms_p50, cpu_ms_mean}}``.

        Under ``'tick'`` the same of each tick's phases summed (a whole tick).

        :param ticks: the ticks flown (the rows filled).
        :param skip: leading ticks left out: tick 0 waits for the agents' first actions.
        """
        rows = slice(min(skip, max(ticks - 1, 0)), ticks)
        result = {}
        if rows.start >= rows.stop:
            return result
        columns = {**self.column, 'tick': slice(None)}
        for phase, column in columns.items():
            wall, cpu = self.wall_ms[rows, column], self.cpu_ms[rows, column]
            if phase == 'tick':
                wall, cpu = wall.sum(axis=1), cpu.sum(axis=1)
            result[phase] = {'wall_ms_p50': float(np.median(wall)),
                             'wall_ms_mean': float(wall.mean()),
                             'cpu_ms_p50': float(np.median(cpu)),
                             'cpu_ms_mean': float(cpu.mean())}
        return result


def format_summary(summary):
    """Return ``actions 0.61 / 0.40, world ...``: the wall / CPU medians of a ``summary``."""
    if not summary:
        return '(none recorded)'
    return ', '.join(f'{name} {value["wall_ms_p50"]:.2f} / {value["cpu_ms_p50"]:.2f}'
                     for name, value in summary.items())
