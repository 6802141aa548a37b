"""
The ablation table: each learner/reward switch at the same budget, from run folders.

    uav_results ablations docs/runs/ablations/* --at 250000 \
        --markdown docs/runs/ablations/table.md

Reads each run's ``config.yaml`` (the switches) and ``metrics.csv``, and reports the greedy
evaluation at env step ``--at`` (the training-time evaluation episodes, ``training.eval_seed``:
the episodes the switches were chosen on, so these rows are for comparing switches, not
claims), with V(s_0)/MC, the Polyak steps done and the wall time to reach that step.
"""

import argparse
import csv
import math
from pathlib import Path
import sys

import yaml

SWITCHES = (('world', 'obs_mode'), ('world', 'credit'), ('world', 'obs_num_users'),
            ('world', 'obs_num_uavs'),
            ('learner', 'advantage_weight'), ('learner', 'critic'), ('learner', 'tau'),
            ('learner', 'target_update_clock'), ('learner', 'actor_hidden'),
            ('learner', 'n_step'), ('learner', 'dueling'), ('learner', 'gamma'),
            ('learner', 'teacher'), ('learner', 'teacher_weight'),
            ('learner', 'teacher_weight_end'), ('learner', 'teacher_margin'),
            ('world', 'alpha_col'),
            ('training', 'update_to_data_ratio'), ('training', 'epsilon_fraction'),
            ('training', 'total_env_steps'), ('curriculum', 'enabled'))


def row_at(run, step):
    """Return the metrics.csv row of the greedy evaluation at ``step`` (None if absent)."""
    with open(run / 'metrics.csv', newline='') as f:
        for row in csv.DictReader(f):
            if int(row['env_steps']) == step and row['eval/throughput_mbps'] not in ('', 'nan'):
                return row
    return None


def switches(run):
    """Return the switch values of a run from its resolved config."""
    params = yaml.safe_load((run / 'config.yaml').read_text())['/**']['ros__parameters']
    return [str(params.get(section, {}).get(key, '?')).replace(', ', ',')
            for section, key in SWITCHES]


def main(argv=None):
    """Print (and write) the table."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('runs', type=Path, nargs='+')
    parser.add_argument('--at', type=int, required=True, help='env step to compare at')
    parser.add_argument('--markdown', type=Path)
    args = parser.parse_args(argv)
    header = ['run'] + [key for _, key in SWITCHES] + [
        'greedy thr (Mbit/s)', 'collision penalty', 'V(s0)/MC', 'soft updates', 'wall (min)']
    lines = ['| ' + ' | '.join(header) + ' |', '|---' * len(header) + '|']
    for run in args.runs:
        row = row_at(run, args.at)
        if row is None:
            print(f'ablation_table: {run}: no greedy evaluation at {args.at}', file=sys.stderr)
            continue
        cells = [run.name] + switches(run) + [
            f"{float(row['eval/throughput_mbps']):.3f}",
            f"{float(row['eval/collision_penalty']):.3f}",
            f"{float(row['eval/value_calibration']):.2f}"
            if not math.isnan(float(row['eval/value_calibration'] or 'nan')) else '-',
            row['train/soft_updates'], f"{float(row['wall_s']) / 60:.1f}"]
        lines.append('| ' + ' | '.join(cells) + ' |')
    text = '\n'.join(lines) + '\n'
    print(text, end='')
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
