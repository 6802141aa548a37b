"""
Greedy evaluations of groups of training seeds, side by side: one ablation as a figure.

    uav_results compare --group "extended o_i" docs/runs/release_extended/seed_* \
        --group "pairs o_i" docs/runs/release/seed_* --out docs/figures/obs_mode_ablation.png

Each group is runs of one configuration over training seeds (``uav_train`` folders). For
every metric drawn (greedy throughput and collision-risk penalty on the training-time
evaluation episodes, from ``metrics.csv``) it plots each group's mean over seeds (line) and
range (band) against env steps, and the heuristics of the first run's ``baselines.json``
(dashed; the same episodes). Also prints, per group, the mean at a few env steps.
"""

import argparse
import csv
import json
from pathlib import Path
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402, I100
import numpy as np  # noqa: E402

METRICS = (('throughput_mbps', 'greedy throughput (Mbit/s)'),
           ('collision_penalty', 'greedy collision-risk penalty P_col'))
HEURISTICS = ('safe_greedy', 'spacing_coop')


def evaluations(run, key):
    """Return ``(env_steps, values)`` of a run's greedy evaluations of ``eval/<key>``."""
    steps, values = [], []
    with open(run / 'metrics.csv', newline='') as f:
        for row in csv.DictReader(f):
            value = row.get(f'eval/{key}', '')
            if value not in ('', 'nan'):
                steps.append(int(row['env_steps']))
                values.append(float(value))
    return np.array(steps), np.array(values)


def group_curve(runs, key):
    """Return the env steps every run evaluated at and the ``(runs, steps)`` values."""
    curves = [evaluations(run, key) for run in runs]
    common = sorted(set.intersection(*(set(steps.tolist()) for steps, _ in curves)))
    table = np.array([[values[list(steps).index(s)] for s in common]
                      for steps, values in curves])
    return np.array(common), table


def parse(argv):
    """Parse ``--group NAME RUN...`` (repeatable), ``--out``."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--group', nargs='+', action='append', required=True,
                        metavar=('NAME', 'RUN'), help='a label, then its run folders')
    parser.add_argument('--out', type=Path, required=True, help='PNG to write')
    parser.add_argument('--at', type=int, nargs='*', default=[100000, 300000, 600000, 1200000])
    args = parser.parse_args(argv)
    for group in args.group:
        if len(group) < 2:
            parser.error(f'--group {group[0]}: no run folders')
        missing = [r for r in group[1:] if not (Path(r) / 'metrics.csv').is_file()]
        if missing:
            parser.error(f'--group {group[0]}: no metrics.csv in {", ".join(missing)}')
    return args


def main(argv=None):
    """Draw the figure; print the means at ``--at``."""
    args = parse(argv)
    groups = [(group[0], [Path(r) for r in group[1:]]) for group in args.group]
    baselines = json.loads((groups[0][1][0] / 'baselines.json').read_text())
    figure, axes = plt.subplots(1, len(METRICS), figsize=(6 * len(METRICS), 4.2))
    for axis, (key, label) in zip(axes, METRICS):
        for name, runs in groups:
            steps, table = group_curve(runs, key)
            line, = axis.plot(steps, table.mean(axis=0), label=f'{name} ({len(runs)} seeds)')
            axis.fill_between(steps, table.min(axis=0), table.max(axis=0), alpha=0.2,
                              color=line.get_color())
            if key == 'throughput_mbps':
                cells = [f'{s // 1000}k {table[:, list(steps).index(s)].mean():.3f}'
                         for s in args.at if s in steps]
                print(f'compare_runs: {name}: ' + ', '.join(cells))
        for entry in baselines:
            if entry['policy'] in HEURISTICS:
                axis.axhline(entry[key]['mean'], linestyle='--', linewidth=1, color='grey'
                             if entry['policy'] != 'safe_greedy' else 'black',
                             label=entry['policy'])
        axis.set_xlabel('environment steps')
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    figure.suptitle('greedy evaluations on the training-time episodes: mean and range over seeds')
    figure.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(args.out, dpi=110)
    print(f'compare_runs: wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
