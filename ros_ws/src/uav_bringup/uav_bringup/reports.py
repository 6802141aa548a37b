"""What the launcher reports of a mission: where its wall time went, the metrics table."""

import json
from pathlib import Path
import re

from uav_common.node_lifecycle import READY_TEXT
from uav_relay_sim.tick_phases import format_summary

READY_LINE = re.compile(r'^\[\w+\] \[(\d+(?:\.\d+)?)\] \[[^\]]*\]: '
                        + re.escape(READY_TEXT) + '$', re.MULTILINE)


def mission_phases(log_dir, launched, started, sim_phases, exited):
    """
    Return the phases of a mission, in s since launch (wall clock), and the spans between.

    Processes started; every node ready (the last one's "node ready" log line, first start
    only); graph connected, first tick (tick 0's observations out), last tick (its step
    done), from the simulator; every process exited.
    """
    ready = []
    for log in Path(log_dir).glob('*.log'):
        match = READY_LINE.search(log.read_text(errors='replace'))
        if match:
            ready.append(float(match.group(1)))
    at = {'processes_started': started, 'nodes_ready': max(ready) if ready else None,
          **{k: sim_phases.get(k) for k in ('graph_connected', 'first_tick', 'last_tick')},
          'all_exited': exited}
    phases = {f'{k}_s': (round(v - launched, 3) if v is not None else None)
              for k, v in at.items()}
    if at['first_tick'] is not None and at['last_tick'] is not None:
        phases['launch_to_first_tick_s'] = phases['first_tick_s']
        phases['ticks_s'] = round(at['last_tick'] - at['first_tick'], 3)
        phases['last_tick_to_exit_s'] = round(exited - at['last_tick'], 3)
    return phases


def format_phases(phases):
    """Return the launcher's one line about where a mission's wall time went."""
    def show(key):
        value = phases.get(key)
        return '-' if value is None else f'{value:.1f} s'
    return (f'run_swarm: launch -> processes started {show("processes_started_s")} -> nodes '
            f'ready {show("nodes_ready_s")} -> graph connected {show("graph_connected_s")} '
            f'-> first tick {show("first_tick_s")}; ticks {show("ticks_s")}; last tick -> '
            f'all exited {show("last_tick_to_exit_s")}')


def format_results(summaries):
    """Return the missions' metrics side by side (mean +- 95 % CI)."""
    keys = ('throughput_mbps', 'collision_rate', 'collision_penalty', 'jammer_distance_m',
            'global_reward', 'ticks_per_s', 'fallbacks')
    header = ['policy', *keys]
    rows = []
    for name, summary in summaries:
        cells = [name]
        for key in keys:
            value = summary[key]
            if isinstance(value, dict):
                ci = value['ci95']
                cells.append(f'{value["mean"]:.4g}' + (f' +- {ci:.2g}' if ci is not None else ''))
            else:
                cells.append(f'{value:.4g}')
        rows.append(cells)
    widths = [max(len(r[i]) for r in [header] + rows) for i in range(len(header))]
    lines = ['  '.join(c.ljust(w) for c, w in zip(r, widths)) for r in [header] + rows]
    lines.insert(1, '  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def complete_summary(run_dir, swarm, restarts, times):
    """
    Add what the launcher saw to the simulator's ``summary.json``, print its phases.

    :param swarm: the run's ``supervisor.Swarm``, stopped.
    :param restarts: ``{name: restarts}`` (``supervisor.watch``).
    :param times: ``(launched, started, exited)``, wall-clock seconds.
    :return: the summary as written.
    """
    launched, started, exited = times
    summary = json.loads((run_dir / 'summary.json').read_text())
    summary['restarts'] = restarts
    summary['shm_segments_removed'] = len(swarm.removed_segments)
    summary['exits'] = swarm.exits  # 0 for a clean stop; -11 would be a crash on the way out
    summary['teardown_hung'] = swarm.teardown_hung  # exited 1 by stop_node's watchdog
    summary['phases_s'] = mission_phases(run_dir / 'logs', launched, started,
                                         summary.get('phases', {}), exited)
    print(format_phases(summary['phases_s']), flush=True)
    if summary.get('tick_phases_ms'):
        print("run_swarm: a tick's phases (medians, the simulator's wall / CPU ms): "
              + format_summary(summary['tick_phases_ms']), flush=True)
    (run_dir / 'summary.json.tmp').write_text(json.dumps(summary, indent=2) + '\n')
    (run_dir / 'summary.json.tmp').replace(run_dir / 'summary.json')
    return summary
