"""
Part 7 (``--only startup``): start-up and shut-down of the default mission.

``scripts/run_swarm.sh``'s job (the learned policy, then safe_greedy, 100 ticks of 16
worlds each, with their plots): its wall time, and per mission launch -> first tick and
last tick -> every process exited, with forked nodes, exec'ed ones and forked ones on the
compiled world, the order rotating; with ``--baseline REF`` also REF's ``run_swarm.sh``.
"""

import json
import statistics

import numpy as np
from uav_tools.bench.swarm.baseline_tree import Baseline
from uav_tools.bench.swarm.missions import report_part
from uav_tools.harness import REPO, rotated, run_logged


STARTUPS = {'fork': (('--spawn', 'fork'), {}), 'exec': (('--spawn', 'exec'), {}),
            'fork, compiled world': (('--spawn', 'fork'), {'UAV_WORLD_KERNEL': 'numba'})}
"""The launches compared: forked nodes (the default), exec'ed ones, and forked ones whose
world steps with the compiled kernel instead of the numpy reference (what numba's import
and cache load cost a short mission)."""


def startup_cost(root, pairs, baseline=None):
    """
    Run the default mission in each way of ``STARTUPS``, the order rotated each run.

    With ``baseline`` (a ``Baseline`` tree), its ``scripts/run_swarm.sh`` is one more way
    (``'fork, <commit>'``, its defaults), in the same rotation.
    """
    launches = dict(STARTUPS)
    if baseline is not None:
        launches[f'fork, {baseline.commit}'] = (('--spawn', 'fork'), {})
    runs = {name: [] for name in launches}
    # Set up first (a build after an edit is not start-up): run_swarm.sh checks it anew.
    run_logged([str(REPO / 'scripts' / 'setup.sh')], root / 'startup_setup.log')
    for pair in range(pairs):
        for name in rotated(pair, launches):
            arguments, env = launches[name]
            tag = f'startup_{name.replace(", ", "_").replace(" ", "_")}_{pair}'
            run_dir = root / tag
            tree = baseline if name not in STARTUPS else None
            script = (tree.path if tree else REPO) / 'scripts' / 'run_swarm.sh'
            command = [str(script), *arguments, '--run-dir', str(run_dir)]
            if tree:
                command = [*tree.clean_env(), *command]
            _, seconds = run_logged(command, root / f'{tag}.log', env=env)
            phases = [json.loads((run_dir / mission / 'summary.json').read_text())['phases_s']
                      for mission in ('ctde', 'safe_greedy')]
            runs[name].append({
                'wall_s': seconds,
                'launch_to_first_tick_s': [p['launch_to_first_tick_s'] for p in phases],
                'last_tick_to_exit_s': [p['last_tick_to_exit_s'] for p in phases]})
            print(f'startup: {name}, run {pair + 1}/{pairs}: {seconds:.1f} s wall, '
                  f'first tick {runs[name][-1]["launch_to_first_tick_s"]} s, exit '
                  f'{runs[name][-1]["last_tick_to_exit_s"]} s', flush=True)
    medians = {name: {key: statistics.median(
        value for run in runs[name] for value in np.atleast_1d(run[key]))
        for key in ('wall_s', 'launch_to_first_tick_s', 'last_tick_to_exit_s')}
        for name in launches}
    result = {'runs': runs, 'median': medians, 'pairs': pairs,
              'wall_ratio_fork_to_exec': medians['fork']['wall_s'] / medians['exec']['wall_s'],
              'wall_ratio_compiled_to_numpy_world': (medians['fork, compiled world']['wall_s']
                                                     / medians['fork']['wall_s'])}
    if baseline is not None:
        result['baseline'] = baseline.commit
        result['wall_ratio_this_to_baseline'] = (
            medians['fork']['wall_s'] / medians[f'fork, {baseline.commit}']['wall_s'])
    return result


def startup_targets(startup):
    """Return the start-up targets of the default (forked) launch."""
    fork = startup['median']['fork']
    return {
        'startup_wall_s': {'target': 'run_swarm.sh (both missions) <= 12 s',
                           'value': fork['wall_s'], 'met': bool(fork['wall_s'] <= 12)},
        'startup_first_tick_s': {'target': 'launch -> first tick <= 3 s',
                                 'value': fork['launch_to_first_tick_s'],
                                 'met': bool(fork['launch_to_first_tick_s'] <= 3)},
        'startup_exit_s': {'target': 'last tick -> all exited <= 1 s',
                           'value': fork['last_tick_to_exit_s'],
                           'met': bool(fork['last_tick_to_exit_s'] <= 1)},
    }


def startup_lines(startup):
    """Return the printed lines of the start-up measurement."""
    lines = []
    for name, m in startup['median'].items():
        lines.append(f'startup: {name}: median run_swarm.sh {m["wall_s"]:.2f} s, '
                     f'launch -> first tick {m["launch_to_first_tick_s"]:.2f} s, last tick -> '
                     f'all exited {m["last_tick_to_exit_s"]:.2f} s ({startup["pairs"]} runs)')
    lines.append(f'startup: wall fork / exec {startup["wall_ratio_fork_to_exec"]:.3f}')
    if 'wall_ratio_compiled_to_numpy_world' in startup:
        lines.append('startup: wall compiled / numpy world '
                     f'{startup["wall_ratio_compiled_to_numpy_world"]:.3f}')
    if 'wall_ratio_this_to_baseline' in startup:
        lines.append(f'startup: wall this / {startup["baseline"]} '
                     f'{startup["wall_ratio_this_to_baseline"]:.3f}')
    return lines


def report_startup(args, startup):
    """Print and write the start-up part alone (``--only startup``)."""
    return report_part(args, 'startup', startup, startup_targets(startup),
                       startup_lines(startup))


def run(args, root):
    """``--only startup``: part 7 alone (with ``--baseline``, REF's launch beside)."""
    baseline = Baseline(args.baseline, root) if args.baseline else None
    try:
        return report_startup(args, startup_cost(root, args.startup_pairs, baseline))
    finally:
        if baseline is not None:
            baseline.remove()
