"""
Benchmark the TorchRL face of the world against ``RelayWorld.step`` alone, side by side.

    uav_bench torchrl --sizes 16 256 --json docs/runs/bench_torchrl_env.json

For each B, rounds alternate (the order flipping every round) between stepping a
``RelayWorld`` (with the resets of the worlds whose episode ended) and stepping a
``RelayTorchEnv`` of the same worlds through TorchRL's ``step_and_maybe_reset``, the same
random allowed actions on both, on the same kernel; it prints each side's env-steps/s, the
per-round ratios env / world and their median (target at B = 256: >= 0.5). One torch and
one BLAS thread, as an environment worker has.
"""

import argparse
from pathlib import Path
import platform
import statistics
import time

import numpy as np
import torch
from uav_common.world_config import load_world_config
from uav_relay_sim.torchrl_env import GROUP, RelayTorchEnv
from uav_relay_sim.world import RelayWorld
from uav_tools.harness import ab_order, write_json


def world_round(world, actions):
    """Step ``world`` through ``actions`` (T, B, N); return the seconds taken."""
    begin = time.perf_counter()
    for step_actions in actions:
        step = world.step(step_actions)
        done = step.terminated | step.truncated
        if done.any():
            world.reset_worlds(done)
    return time.perf_counter() - begin


def env_round(env, td, actions):
    """Step ``env`` through ``actions`` from ``td``; return (seconds, the next td)."""
    begin = time.perf_counter()
    for step_actions in actions:
        td.set((GROUP, 'action'), step_actions)
        _, td = env.step_and_maybe_reset(td)
    return time.perf_counter() - begin, td


def measure(size, steps, rounds, kernel):
    """Return the numbers of one B."""
    config = load_world_config()
    rng = np.random.default_rng(size)
    actions = rng.integers(0, config.num_actions, (steps, size, config.num_uavs))
    torch_actions = torch.from_numpy(actions)
    world = RelayWorld(config, size, kernel=kernel)
    world.reset(0)
    env = RelayTorchEnv(num_worlds=size, world_config=config, kernel=kernel)
    td = env.reset()
    world_round(world, actions[:5])  # warm: numba's cache load, first allocations
    _, td = env_round(env, td, torch_actions[:5])
    world_s, env_s = [], []
    for index in range(rounds):
        for side in ab_order(index, ('world', 'env')):
            if side == 'world':
                world_s.append(world_round(world, actions))
            else:
                seconds, td = env_round(env, td, torch_actions)
                env_s.append(seconds)
    ratios = [w / e for w, e in zip(world_s, env_s)]
    return {'num_worlds': size, 'steps_per_round': steps, 'rounds': rounds,
            'kernel': world.kernel if hasattr(world, 'kernel') else kernel,
            'world_env_steps_per_s': size * steps / statistics.median(world_s),
            'torchrl_env_steps_per_s': size * steps / statistics.median(env_s),
            'ratios': ratios, 'median_ratio': statistics.median(ratios)}


def main(argv=None):
    """Measure, print, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[16, 256])
    parser.add_argument('--steps', type=int, default=200, help='steps per round')
    parser.add_argument('--rounds', type=int, default=6)
    parser.add_argument('--kernel', default='auto', help="the world's kernel (both sides)")
    parser.add_argument('--json', type=Path)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    results = {'cpu': platform.processor() or platform.machine(),
               'date': time.strftime('%Y-%m-%d'), 'sizes': []}
    for size in args.sizes:
        result = measure(size, args.steps, args.rounds, args.kernel)
        results['sizes'].append(result)
        print(f'B={size}: world {result["world_env_steps_per_s"]:,.0f} env-steps/s, TorchRL '
              f'env {result["torchrl_env_steps_per_s"]:,.0f}; env / world per round '
              + ', '.join(f'{r:.2f}' for r in result['ratios'])
              + f'; median {result["median_ratio"]:.2f}', flush=True)
    big = [r for r in results['sizes'] if r['num_worlds'] == 256]
    if big:
        met = big[0]['median_ratio'] >= 0.5
        results['target'] = {'target': 'B = 256: TorchRL env >= 0.5x RelayWorld.step',
                             'value': big[0]['median_ratio'], 'met': met}
        print(f'target B = 256 >= 0.5x: {big[0]["median_ratio"]:.2f} -> '
              + ('met' if met else 'MISSED'))
    write_json(args.json, results)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
