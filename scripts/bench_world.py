#!/usr/bin/env python3
"""
Benchmark the batched world against a naive per-world loop over the same model.

    python scripts/bench_world.py --json runs/bench_world.json

For each B it measures env-steps per second of one RelayWorld of B worlds and of a Python
loop over B single-world RelayWorlds (the same model, world by world), side by side in
this run, and prints their ratio; microseconds per step at B = 1 as well. Actions are
uniform random, episodes reset as they end. It also checks that both give the same rewards.
"""

import argparse
import json
from pathlib import Path
import sys
import time

import numpy as np
from uav_common.world_config import WorldConfig
from uav_relay_sim.world import RelayWorld


def run_batched(config, num_worlds, actions, seed):
    """Step one batched world through ``actions`` ``(T, B, N)``; return (seconds, rewards)."""
    world = RelayWorld(config, num_worlds)
    world.reset(seed)
    rewards = []
    start = time.perf_counter()
    for step_actions in actions:
        step = world.step(step_actions)
        rewards.append(step.global_reward)
        done = step.terminated | step.truncated
        if done.any():
            world.reset_worlds(done)
    return time.perf_counter() - start, np.array(rewards)


def run_naive(config, num_worlds, actions, seed):
    """Step B single worlds one after another through the same actions."""
    worlds = [RelayWorld(config, 1) for _ in range(num_worlds)]
    for index, world in enumerate(worlds):
        world.reset(seed, world_ids=[index])
    rewards = np.zeros(actions.shape[:2])
    start = time.perf_counter()
    for t, step_actions in enumerate(actions):
        for index, world in enumerate(worlds):
            step = world.step(step_actions[index:index + 1])
            rewards[t, index] = step.global_reward[0]
            done = step.terminated | step.truncated
            if done.any():
                world.reset_worlds(done)
    return time.perf_counter() - start, rewards


def main(argv=None):
    """Measure, print a table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[1, 16, 256, 1024])
    parser.add_argument('--env-steps', type=int, default=30000,
                        help='env-steps per measurement of the batched world (B x T)')
    parser.add_argument('--naive-env-steps', type=int, default=3000,
                        help='env-steps per measurement of the naive loop')
    parser.add_argument('--repeats', type=int, default=3, help='best of this many')
    parser.add_argument('--json', type=Path)
    args = parser.parse_args(argv)
    config = WorldConfig()
    rng = np.random.default_rng(0)
    steps_per_s, naive_per_s, ratio = {}, {}, {}
    print(f'{"B":>6} {"batched env-steps/s":>20} {"naive env-steps/s":>18} {"ratio":>7}')
    for size in args.sizes:
        steps = max(20, args.env_steps // size)
        naive_steps = max(3, args.naive_env_steps // size)
        actions = rng.integers(0, config.num_actions, (steps, size, config.num_uavs))
        best, best_naive = np.inf, np.inf
        for _ in range(args.repeats):  # interleaved, so both see the same machine state
            seconds, rewards = run_batched(config, size, actions, seed=1)
            best = min(best, seconds / steps)
            seconds, naive_rewards = run_naive(config, size, actions[:naive_steps], seed=1)
            best_naive = min(best_naive, seconds / naive_steps)
        if not np.allclose(rewards[:naive_steps], naive_rewards, rtol=1e-12, atol=1e-12):
            print(f'bench_world: batched and per-world results differ at B={size}',
                  file=sys.stderr)
            return 1
        steps_per_s[str(size)] = size / best
        naive_per_s[str(size)] = size / best_naive
        ratio[str(size)] = best_naive / best
        print(f'{size:>6} {steps_per_s[str(size)]:>20,.0f} {naive_per_s[str(size)]:>18,.0f} '
              f'{ratio[str(size)]:>6.1f}x')
        if size == 1:
            print(f'       B = 1: {best * 1e6:.0f} us per step')
    result = {'steps_per_s': steps_per_s, 'naive_steps_per_s': naive_per_s,
              'ratio_vs_naive': ratio}
    if '1' in steps_per_s:
        result['us_per_step_b1'] = 1e6 / steps_per_s['1']
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
