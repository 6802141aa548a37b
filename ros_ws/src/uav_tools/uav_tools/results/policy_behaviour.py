"""
How each policy flies: altitude, stays, power levels, relays and each hop's rate.

    uav_results behaviour models/ctde_default.pt --episodes 16 --seed 1000

Flies a trained policy (greedy), with its power forced to the highest level as well, every
heuristic and the planner reference on the same episodes, and prints per policy the mean
over steps, worlds and UAVs of: altitude (m), the fraction of stays and of each power
level among the applied actions, relaying UAVs and served pairs per world, the mean uplink
and downlink rate of a pair (Mbit/s; 0 for an unserved pair), the throughput, and what
the learner optimises: the mean r_i of a UAV (at the world's configured weights, not the
curriculum's), its credit R_i and assignment bonus B_assign, and the global reward R_t.
It is a diagnostic: where the learned swarm loses to a heuristic (a hop, the altitude, the
power, its own objective), not a result.
"""

import argparse
import json
from pathlib import Path
import sys

import numpy as np
from uav_agent.baselines import BASELINES, make_baseline
from uav_agent.planner import PLANNER_NAME, PlannerPolicy
from uav_common.baseline_config import BaselineConfig
from uav_common.world_config import load_world_config
from uav_relay_sim.evaluation import evaluate
from uav_trainer.policy_file import GreedyActorPolicy, load_actors


class Behaviour:
    """An ``evaluate`` observer that averages what the module docstring lists."""

    def __init__(self, world_config):
        """Start empty."""
        self.config, self.sums, self.steps = world_config, {}, 0

    def reset(self, ids, reset):
        """Nothing to do at an episode's start."""

    def step(self, ids, step):
        """Add one step of every world."""
        c, info = self.config, step.info
        n, levels = c.num_uavs, len(c.power_levels_w)
        move, level = np.divmod(info['applied_actions'], levels)
        values = {
            'altitude_m': step.state[:, :3 * n].reshape(-1, n, 3)[..., 2].mean(),
            'stay': (move == 0).mean(),
            **{f'power_{k}': (level == k).mean() for k in range(levels)},
            'relaying_uavs': (info['pairs_per_uav'] > 0).sum(axis=1).mean(),
            'served_pairs': (info['assignment'] >= 0).sum(axis=1).mean(),
            'uplink_mbps': info['uplink_rate_bps'].mean() / 1e6,
            'downlink_mbps': info['downlink_rate_bps'].mean() / 1e6,
            'throughput_mbps': info['throughput_mbps'].mean(),
            # What the actors are trained on: r_i and its terms (R_i, B_assign), per UAV.
            'individual_reward': step.individual_rewards.mean(),
            'credit_mbps': info['individual_terms'][..., 0].mean(),
            'assign_bonus': info['individual_terms'][..., 1].mean(),
            'global_reward': step.global_reward.mean(),
        }
        for key, value in values.items():
            self.sums[key] = self.sums.get(key, 0.0) + float(value)
        self.steps += 1

    def means(self):
        """Return the averages."""
        return {key: value / self.steps for key, value in self.sums.items()}


class HighestPower:
    """A policy's moves at the highest power level."""

    def __init__(self, policy, levels):
        """Wrap ``policy``."""
        self.policy, self.levels = policy, levels

    def __call__(self, view):
        """Return the policy's actions with the power level replaced."""
        actions = np.asarray(self.policy(view))
        return actions // self.levels * self.levels + self.levels - 1


def main(argv=None):
    """Fly every policy; print the table; write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('policy', type=Path, help='a policy.pt or checkpoint')
    parser.add_argument('--episodes', type=int, default=16)
    parser.add_argument('--seed', type=int, default=1000)
    parser.add_argument('--json', type=Path)
    args = parser.parse_args(argv)
    actors, trained_world = load_actors(args.policy)
    config = load_world_config(overrides=trained_world)
    levels = len(config.power_levels_w)
    ctde = GreedyActorPolicy(actors)
    policies = [('ctde', ctde), ('ctde, highest power', HighestPower(ctde, levels))]
    policies += [(name, make_baseline(name, config, BaselineConfig(), seed=0))
                 for name in BASELINES if name != 'random']
    policies.append((f'{PLANNER_NAME} (reference)', PlannerPolicy(config, BaselineConfig())))
    results = {}
    for name, policy in policies:
        observer = Behaviour(config)
        evaluate(policy, config, args.episodes, args.seed, num_worlds=args.episodes,
                 observer=observer)
        results[name] = observer.means()
        print(f'policy_behaviour: {name} done', file=sys.stderr, flush=True)
    keys = list(next(iter(results.values())))
    print('| policy | ' + ' | '.join(keys) + ' |')
    print('|' + '---|' * (len(keys) + 1))
    for name, values in results.items():
        print(f'| {name} | ' + ' | '.join(f'{values[k]:.3f}' for k in keys) + ' |')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({'policy': str(args.policy), 'episodes': args.episodes,
                                         'seed': args.seed, 'results': results}, indent=2)
                             + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
