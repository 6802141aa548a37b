#!/usr/bin/env python3
"""
Results over training seeds, on held-out episodes: every trained policy, heuristic, planner.

    python scripts/seed_results.py RUN [RUN ...] --episodes 64 --seed 5000 \
        --json docs/runs/heldout.json --markdown docs/runs/heldout.md

Each RUN is a finished ``uav_train`` folder (its ``policy.pt`` is flown greedily in the
world it was trained in). Every policy flies the same ``--episodes`` episodes of ``--seed``:
pick a seed used neither in training (``training.seed``) nor in the training-time
evaluations (``training.eval_seed``), so nothing was tuned on them. Reports, per metric,
the mean and 95 % CI over the episodes for each seed, and across seeds the mean of the
seed means with a Student-t 95 % CI over the seeds; every heuristic and the planner
reference on the same episodes; and each policy's throughput over the best heuristic's
(random, a lower bound, is never the best).
"""

import argparse
import json
import math
from pathlib import Path
import sys

import numpy as np
from tqdm import tqdm
from uav_agent.baselines import BASELINES, make_baseline
from uav_agent.policy_file import GreedyActorPolicy, load_actors
from uav_bringup.planner import PLANNER_NAME, PlannerPolicy
from uav_common.baseline_config import BaselineConfig
from uav_common.world_config import load_world_config
from uav_relay_sim.evaluation import evaluate

KEYS = ('throughput_mbps', 'collision_rate', 'collision_penalty', 'jammer_distance_m',
        'global_reward')
# Student-t 97.5 % quantiles by degrees of freedom (scipy is not a dependency).
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
        9: 2.262, 10: 2.228}


def across(means):
    """Return the mean of per-seed means and the half-width of its t 95 % CI."""
    means = np.asarray(means, dtype=float)
    if len(means) < 2:
        return float(means.mean()), None
    half = T975.get(len(means) - 1, 1.96) * means.std(ddof=1) / math.sqrt(len(means))
    return float(means.mean()), float(half)


def cell(mean, ci95):
    """Format mean +- CI."""
    return f'{mean:.3f}' + (f' ± {ci95:.3f}' if ci95 is not None else '')


def main(argv=None):
    """Evaluate; print and write the tables."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('runs', type=Path, nargs='+', help='finished uav_train run folders')
    parser.add_argument('--episodes', type=int, default=64)
    parser.add_argument('--seed', type=int, default=5000, help='held-out evaluation seed')
    parser.add_argument('--worlds', type=int, default=64, help='episodes flown side by side')
    parser.add_argument('--json', type=Path)
    parser.add_argument('--markdown', type=Path)
    args = parser.parse_args(argv)
    trained = []
    for run in args.runs:
        policy = run / 'policy.pt'
        if not policy.is_file():
            print(f'seed_results: error: {policy} is missing (is {run} a finished run?)',
                  file=sys.stderr)
            return 2
        actors, world = load_actors(policy)
        trained.append((run, actors, load_world_config(overrides=world)))
    world_config = trained[0][2]
    for run, _, other in trained[1:]:
        if other != world_config:
            print(f'seed_results: error: {run} was trained in another world than '
                  f'{trained[0][0]}', file=sys.stderr)
            return 2
    policies = [(f'ctde ({run.name})', GreedyActorPolicy(actors)) for run, actors, _
                in trained]
    policies += [(name, make_baseline(name, world_config, seed=args.seed))
                 for name in BASELINES]
    policies.append((PLANNER_NAME, PlannerPolicy(world_config, BaselineConfig())))
    results = {}
    for name, policy in tqdm(policies, desc='policies', file=sys.stderr, disable=None):
        _, summary = evaluate(policy, world_config, args.episodes, args.seed,
                              num_worlds=args.worlds)
        results[name] = {k: summary[k] for k in KEYS}
    heuristics = [n for n in BASELINES if n != 'random']
    best = max(heuristics, key=lambda n: results[n]['throughput_mbps']['mean'])
    seeds = [name for name, _ in policies[:len(trained)]]
    combined = {k: across([results[s][k]['mean'] for s in seeds]) for k in KEYS}
    ratios = {s: results[s]['throughput_mbps']['mean'] / results[best]['throughput_mbps'][
        'mean'] for s in seeds}
    payload = {'episodes': args.episodes, 'seed': args.seed, 'best_heuristic': best,
               'results': results, 'ctde_across_seeds': {
                   k: {'mean': m, 'ci95': c} for k, (m, c) in combined.items()},
               'throughput_ratio_to_best_heuristic': ratios}
    lines = [f'Held-out: {args.episodes} episodes of seed {args.seed}; ± is the 95 % CI '
             'over episodes (over seeds for the across-seeds row).', '',
             '| policy | ' + ' | '.join(KEYS) + ' | thr / ' + best + ' |',
             '|---' * (len(KEYS) + 2) + '|']

    def cells(name):
        return ' | '.join(cell(results[name][k]['mean'], results[name][k]['ci95'])
                          for k in KEYS)
    for name in seeds:
        lines.append(f'| {name} | {cells(name)} | {ratios[name]:.2f}x |')
    mean_ratio = combined['throughput_mbps'][0] / results[best]['throughput_mbps']['mean']
    lines.append(f'| **ctde, {len(seeds)} seeds** | ' + ' | '.join(
        cell(*combined[k]) for k in KEYS) + f' | {mean_ratio:.2f}x |')
    for name in list(BASELINES) + [PLANNER_NAME]:
        label = f'{name} (reference)' if name == PLANNER_NAME else name
        ratio = results[name]['throughput_mbps']['mean'] / results[best]['throughput_mbps'][
            'mean']
        lines.append(f'| {label} | {cells(name)} | {ratio:.2f}x |')
    text = '\n'.join(lines) + '\n'
    print(text, end='')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(payload, indent=2) + '\n')
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
