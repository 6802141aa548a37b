"""
A training checkpoint's vital signs: the critic's V(s_0) against the Monte-Carlo return.

    uav_results calibration RUN/checkpoints/latest.pt --episodes 16 --seed 1000 \
        --json docs/runs/graph_release/seed_0/value_calibration.json

Loads the learning core of a checkpoint (``uav_train``'s or ``trainer_node``'s, without its
replay), flies its actors greedily on ``--episodes`` episodes of ``--seed`` and reports, as
``uav_train``'s evaluations do (``eval/value_calibration``), the mean V(s_0) of the critic,
the mean discounted return under the checkpoint's reward weights, their ratio, and the
greedy metrics; also the learner's update and target-update counts.
"""

import argparse
import json
from pathlib import Path
import sys

from uav_common.registry import resolve_sections
from uav_relay_sim.episode_metrics import METRIC_KEYS
from uav_relay_sim.evaluation import evaluate
from uav_trainer.checkpoint_io import load_checkpoint
from uav_trainer.checkpoints import load_core
from uav_trainer.learning import LearningCore, ValueCalibration
from uav_trainer.policy_file import GreedyActorPolicy


def calibration(path, episodes, seed):
    """Return the checkpoint's calibration, counters and greedy metrics."""
    payload = load_checkpoint(path)
    sections = resolve_sections([], base=payload['configs'])
    core = LearningCore(sections['world'], sections['learner'], sections['training'],
                        sections['curriculum'], device='cpu')
    load_core(core, payload, replay=False)
    observer = ValueCalibration(core.learner, core.reward_weights())
    _, summary = evaluate(GreedyActorPolicy(core.learner.actors), sections['world'], episodes,
                          seed, num_worlds=min(episodes, 64), observer=observer)
    return {'checkpoint': str(path), 'env_steps': int(payload['env_steps']),
            'episodes': episodes, 'seed': seed, **observer.result(),
            'updates': int(core.learner.updates),
            'soft_updates': int(core.learner.soft_updates),
            **{k: summary[k] for k in METRIC_KEYS}}


def main(argv=None):
    """Print the result; write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('checkpoint', type=Path)
    parser.add_argument('--episodes', type=int, default=16)
    parser.add_argument('--seed', type=int, default=1000,
                        help="evaluation seed (uav_train's training-time one by default)")
    parser.add_argument('--json', type=Path)
    args = parser.parse_args(argv)
    try:
        result = calibration(args.checkpoint, args.episodes, args.seed)
    except (ValueError, KeyError, OSError) as error:
        print(f'value_calibration: error: {args.checkpoint}: {error}', file=sys.stderr)
        return 2
    print(f'{args.checkpoint}: V(s_0) {result["value_s0"]:.2f}, MC return '
          f'{result["mc_return"]:.2f}, calibration {result["value_calibration"]:.3f}; '
          f'{result["updates"]} updates, {result["soft_updates"]} target updates; greedy '
          f'throughput {result["throughput_mbps"]["mean"]:.3f} Mbit/s')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
