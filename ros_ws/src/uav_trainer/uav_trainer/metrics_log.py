"""
The training run's metrics.csv: its columns, appending a row, and cutting it back to a step.

Columns are namespaced like TensorBoard tags (``team/throughput_mbps``, ``eval/...``,
``train/...``, ``curriculum/...``); the same names go to TensorBoard.
"""

import csv

from uav_common.reward_terms import WEIGHT_NAMES
from uav_relay_sim.episode_metrics import METRIC_KEYS


def metric_columns(num_agents):
    """Return the metrics.csv columns, namespaced like 'team/throughput_mbps'."""
    columns = ['env_steps', 'iteration', 'wall_s']
    columns += [f'team/{k}' for k in METRIC_KEYS] + [f'eval/{k}' for k in METRIC_KEYS]
    columns += ['losses/critic', 'losses/actor'] + [f'agent_{i}/q_loss'
                                                    for i in range(num_agents)]
    columns += ['train/value', 'train/advantage', 'train/q_abs', 'train/epsilon', 'train/beta',
                'train/updates', 'train/soft_updates', 'train/skipped_batches',
                'train/episodes', 'train/env_steps_per_s', 'eval/value_s0', 'eval/mc_return',
                'eval/value_calibration', 'curriculum/collision_ema', 'curriculum/set_point']
    columns += [f'curriculum/{k}' for k in WEIGHT_NAMES]
    columns += ['losses/teacher', 'train/teacher_agreement', 'train/teacher_weight']
    return columns


def append_row(path, columns, row):
    """Append ``row`` (a mapping over ``columns``) to the CSV at ``path``, header first."""
    new = not path.exists()
    with open(path, 'a', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        if new:
            writer.writeheader()
        writer.writerow(row)


def truncate_rows(path, columns, env_steps):
    """Drop the rows of the CSV at ``path`` logged after ``env_steps`` (a crashed run's)."""
    if not path.exists():
        return
    with open(path, newline='') as f:
        rows = [r for r in csv.DictReader(f) if int(r['env_steps']) <= env_steps]
    with open(path, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
