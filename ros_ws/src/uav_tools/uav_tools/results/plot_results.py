"""
Draw the paper's four figures and the results table from training run folders.

    uav_results plot runs/ctde [more runs ...] [--out DIR] [--window 10]
    uav_results plot --seeds runs/release/seed_* --out docs/figures

With ``--seeds`` the runs are training seeds of one configuration: each figure shows their
mean (line) and range (band), training curves and greedy evaluations alike.

Reads each run's metrics.csv (training curves: 'team/*' under epsilon-greedy exploration,
'eval/*' greedy evaluations), baselines.json (every heuristic on the same evaluation
episodes) and summary.json (the final greedy evaluation). Writes reward_training.png,
throughput_training.png, collision_training.png, distance_jamming.png and results.md.
"""

import argparse
import csv
import json
import math
from pathlib import Path
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402, I100
import numpy as np  # noqa: E402

FIGURES = {
    'reward_training': ('global_reward', 'reward per step', True),
    'throughput_training': ('throughput_mbps', 'total throughput (Mbit/s)', False),
    'collision_training': ('collision_penalty', 'collision penalty P_col per step', False),
    'distance_jamming': ('jammer_distance_m', 'mean UAV-jammer distance (m)', False),
}
# Per run: training curve, greedy evaluations, average individual reward.
RUN_COLORS = [('tab:blue', 'tab:cyan', 'tab:purple'), ('black', 'tab:gray', 'tab:pink')]
TABLE = ('throughput_mbps', 'collision_rate', 'collision_penalty', 'jammer_distance_m',
         'global_reward')


def read_metrics(run):
    """Return {column: float array} of a run's metrics.csv."""
    with open(run / 'metrics.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f'{run / "metrics.csv"}: no rows')
    return {k: np.array([float(r[k]) if r[k] not in ('', 'nan') else math.nan for r in rows])
            for k in rows[0]}


def smooth(values, window):
    """Return the moving average over the last ``window`` finite values (NaNs skipped)."""
    out = np.full(values.shape, math.nan)
    finite = np.flatnonzero(np.isfinite(values))
    for position, index in enumerate(finite):
        out[index] = values[finite[max(0, position - window + 1):position + 1]].mean()
    return out


def seed_band(ax, runs, column, window, color, label, marker=None):
    """Plot the mean over seeds of one column (smoothed unless greedy) and its range."""
    series = []
    for run in runs:
        m = read_metrics(run)
        values = m[column] if marker else smooth(m[column], window)
        keep = np.isfinite(values)
        series.append(dict(zip(m['env_steps'][keep], values[keep])))
    steps = sorted(set.intersection(*(set(s) for s in series)))
    if not steps:
        return
    values = np.array([[s[step] for step in steps] for s in series])
    ax.plot(steps, values.mean(axis=0), (marker or '') + '-', color=color, markersize=3,
            label=f'{label} (mean of {len(runs)} seeds)')
    ax.fill_between(steps, values.min(axis=0), values.max(axis=0), color=color, alpha=0.2)


def plot(runs, out, window, seeds=False):
    """Draw the four figures (``seeds``: the runs are seeds of one configuration)."""
    baselines = json.loads((runs[0] / 'baselines.json').read_text())
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for name, (key, ylabel, with_individual) in FIGURES.items():
        fig, ax = plt.subplots(figsize=(7, 4.2))
        if seeds:
            seed_band(ax, runs, f'team/{key}', window, 'tab:blue',
                      'CTDE - global (training)' if key == 'global_reward'
                      else 'CTDE (training)')
            seed_band(ax, runs, f'eval/{key}', window, 'tab:cyan', 'CTDE (greedy)', 'o')
            if with_individual:
                seed_band(ax, runs, 'team/individual_reward', window, 'tab:purple',
                          'CTDE - avg individual')
        for run_index, run in enumerate([] if seeds else runs):
            m = read_metrics(run)
            steps = m['env_steps']
            label = run.name if len(runs) > 1 else 'CTDE'
            training, greedy_color, individual = RUN_COLORS[run_index % len(RUN_COLORS)]
            ax.plot(steps, smooth(m[f'team/{key}'], window), color=training,
                    label=f'{label} - global (training)'
                    if key == 'global_reward' else f'{label} (training)')
            greedy = np.isfinite(m[f'eval/{key}'])
            ax.plot(steps[greedy], m[f'eval/{key}'][greedy], 'o-', color=greedy_color,
                    markersize=3, label=f'{label} (greedy)')
            if with_individual:
                ax.plot(steps, smooth(m['team/individual_reward'], window), color=individual,
                        label=f'{label} - avg individual')
        for index, result in enumerate(baselines):
            ax.axhline(result[key]['mean'], color=colors[(index + 1) % len(colors)],
                       linestyle='--', linewidth=1.2, label=result['policy'])
        ax.set_xlabel('training environment steps')
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        fig.savefig(out / f'{name}.png', dpi=120)
        plt.close(fig)


def table(runs):
    """Return the markdown results table: the final greedy CTDE, then every baseline."""
    lines = ['| policy | ' + ' | '.join(TABLE) + ' |', '|---' * (len(TABLE) + 1) + '|']

    def row(name, result):
        cells = []
        for key in TABLE:
            mean, ci95 = result[key]['mean'], result[key]['ci95']
            cells.append(f'{mean:.3f}' + (f' ± {ci95:.3f}' if ci95 is not None else ''))
        return f'| {name} | ' + ' | '.join(cells) + ' |'
    for run in runs:
        summary = json.loads((run / 'summary.json').read_text())
        lines.append(row(f'ctde ({run.name})' if len(runs) > 1 else 'ctde', summary))
    for result in json.loads((runs[0] / 'baselines.json').read_text()):
        lines.append(row(result['policy'], result))
    return '\n'.join(lines) + '\n'


def main(argv=None):
    """Plot and tabulate."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('runs', type=Path, nargs='+', help='training run folders')
    parser.add_argument('--out', type=Path, help='output folder (default: RUN/figures)')
    parser.add_argument('--window', type=int, default=10, help='moving-average window (rows)')
    parser.add_argument('--seeds', action='store_true',
                        help='the runs are seeds of one configuration: plot mean and range')
    args = parser.parse_args(argv)
    for run in args.runs:
        for name in ('metrics.csv', 'baselines.json', 'summary.json'):
            if not (run / name).is_file():
                print(f'plot_results: error: {run / name} is missing (is {run} a finished '
                      'uav_train run?)', file=sys.stderr)
                return 2
    out = args.out or args.runs[0] / 'figures'
    out.mkdir(parents=True, exist_ok=True)
    plot(args.runs, out, max(1, args.window), seeds=args.seeds)
    text = table(args.runs)
    (out / 'results.md').write_text(text)
    print(text, end='')
    print(f'plot_results: figures and results.md in {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
