"""The simulator's record of where each tick's wall and CPU time went."""

import time

import numpy as np
from uav_relay_sim.tick_phases import format_summary, PHASES, TickPhases


def busy(seconds):
    """Spin until this process has had ``seconds`` of CPU (however long a loaded host takes)."""
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_each_lap_goes_to_its_phase_and_tick():
    phases = TickPhases(4)
    for tick in range(3):
        phases.row = tick
        time.sleep(0.02)  # waiting: wall, hardly any CPU
        phases.lap('actions')
        busy(0.01)  # computing: 10 ms of CPU, at least as much wall
        phases.lap('world')
        phases.lap('observations')
        phases.lap('bookkeeping')
        phases.lap('bookkeeping')  # a second lap adds to the same tick's phase
    wall, cpu = phases.wall_ms, phases.cpu_ms
    assert (wall[:3, 0] >= 20).all() and (cpu[:3, 0] < 10).all()
    assert (cpu[:3, 1] >= 10).all() and (wall[:3, 1] >= 0.95 * cpu[:3, 1]).all()
    assert (wall[3] == 0).all() and (cpu[3] == 0).all()  # no tick 3 was flown
    summary = phases.summary(3)
    assert list(summary) == [*PHASES, 'tick']
    tick = summary['tick']
    assert tick['wall_ms_p50'] >= 30
    assert np.isclose(tick['wall_ms_mean'], wall[1:3].sum(axis=1).mean())  # tick 0 left out
    assert np.isclose(summary['actions']['wall_ms_mean'], wall[1:3, 0].mean())


def test_laps_past_the_last_row_are_not_kept_and_short_missions_summarise():
    phases = TickPhases(1)
    phases.row = 1  # a tick beyond the mission's (a late bookkeeping lap): nothing written
    phases.lap('world')
    assert (phases.wall_ms == 0).all()
    assert phases.summary(0) == {}
    assert set(phases.summary(1)) == {*PHASES, 'tick'}  # one tick: it is kept


def test_the_printed_line_names_every_phase_with_wall_and_cpu():
    phases = TickPhases(3)
    for tick in range(3):
        phases.row = tick
        for phase in PHASES:
            phases.lap(phase)
    line = format_summary(phases.summary(3))
    assert [part.split()[0] for part in line.split(', ')] == [*PHASES, 'tick']
    assert all(len(part.split(' / ')) == 2 for part in line.split(', '))
    assert format_summary({}) == '(none recorded)'
