"""
Benchmark the batched world, compiled and numpy, against a naive per-world loop.

    uav_bench world --json runs/bench_world.json

For each B it measures, side by side in this run (interleaved, best of ``--repeats``),
env-steps per second of one RelayWorld of B worlds with the compiled kernel
(``kernel='numba'``, ``uav_relay_sim.world_kernel``, its blocks shared by the default
threads: ``RelayWorld.threads``, from B = 128 on), of the same on one thread, of the numpy
reference path (the previous implementation), and of a Python loop over B single-world numpy
RelayWorlds (the naive baseline); it prints the ratios and microseconds per step at B = 1,
and checks the world's targets (B = 1 <= 60 us, B = 256 >= 400,000 env-steps/s and
>= 40x the naive loop). Actions are uniform random, episodes reset as they end; the three
must give the same rewards (to 1e-12 relative). The kernels are compiled (or loaded from
numba's cache) before any timing.

``--previous REV`` also times the compiled kernel of git revision REV (its
``world_kernel*.py``, loaded as modules of their own and compiled once, ~40 s) against
today's, kernel call against kernel call on the same worlds and actions, interleaved, and
prints the ratio: the side-by-side figure for a change to the kernel.
"""

import argparse
import importlib
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np
from uav_common.reward_terms import WEIGHT_NAMES
from uav_common.world_config import WorldConfig
from uav_relay_sim import world_kernel
from uav_relay_sim.world import RelayWorld
from uav_tools import previous_revision
from uav_tools.harness import write_json

KERNEL_DIR = 'ros_ws/src/uav_relay_sim/uav_relay_sim'


def run_batched(config, num_worlds, actions, seed, kernel, threads=None):
    """Step one batched world through ``actions`` ``(T, B, N)``; return (seconds, rewards)."""
    world = RelayWorld(config, num_worlds, kernel=kernel, threads=threads)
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
    worlds = [RelayWorld(config, 1, kernel='numpy') for _ in range(num_worlds)]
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


def load_previous(revision, folder):
    """
    Import the compiled kernel as it was at git ``revision`` (modules of their own).

    Every ``world_kernel*.py`` of that revision is copied into ``folder`` as
    ``previous_world_kernel*.py``, its imports of its sibling modules renamed to match, so
    that a kernel split into several modules runs wholly as it was.
    """
    listing = subprocess.run(['git', 'ls-tree', '--name-only', revision, KERNEL_DIR + '/'],
                             cwd=previous_revision.REPO, capture_output=True, text=True)
    names = [Path(line).name for line in listing.stdout.split()
             if Path(line).name.startswith('world_kernel') and line.endswith('.py')]
    if listing.returncode != 0 or 'world_kernel.py' not in names:
        raise SystemExit(f'uav_bench world: no {KERNEL_DIR}/world_kernel.py at {revision!r}')
    for name in names:
        source = subprocess.run(['git', 'show', f'{revision}:{KERNEL_DIR}/{name}'],
                                cwd=previous_revision.REPO, capture_output=True, text=True,
                                check=True).stdout
        source = source.replace('uav_relay_sim.world_kernel', 'previous_world_kernel')
        (Path(folder) / f'previous_{name}').write_text(source)
    sys.path.insert(0, str(folder))
    return importlib.import_module('previous_world_kernel')


def run_kernel(module, config, num_worlds, actions, seed):
    """
    Step B worlds through ``actions`` by calling ``module.step`` directly.

    No resets (the worlds fly on past the episode's end, the same for every module), so
    only the kernel is timed. ``module.pack_constants`` packs the world's WorldConstants.
    :return: ``(seconds, rewards (T, B))``.
    """
    world = RelayWorld(config, num_worlds, kernel='numba')
    world.reset(seed)
    constants = module.pack_constants(world.constants)
    state, mask, rewards = world.arrays, world.current().action_mask, []
    weights = np.array([world.reward_weights[name] for name in WEIGHT_NAMES])
    start = time.perf_counter()
    for step_actions in actions:
        state.step_count = state.step_count + 1
        out = module.step(*constants, world.power_levels, weights, state.uav, state.users,
                          state.waypoints, state.convoy_offset, state.tx_power, state.keys,
                          state.step_count, step_actions, mask)
        mask = out[2]
        rewards.append(out[6])
    return time.perf_counter() - start, np.array(rewards)


def compare_previous(config, sizes, env_steps, repeats, revision, rng):
    """Time today's kernel and ``revision``'s side by side; return per-B figures."""
    result = {'revision': revision, 'steps_per_s': {}, 'previous_steps_per_s': {},
              'ratio': {}}
    with tempfile.TemporaryDirectory() as folder:
        previous = load_previous(revision, folder)
        print(f"uav_bench world: compiling {revision}'s kernel (not cached) ...", flush=True)
        warm_actions = rng.integers(0, config.num_actions, (2, 2, config.num_uavs))
        run_kernel(previous, config, 2, warm_actions, 0)
        print(f'{"B":>6} {"today env-steps/s":>18} {revision + " env-steps/s":>24} '
              f'{"today/previous":>15}')
        for size in sizes:
            steps = max(20, env_steps // size)
            actions = rng.integers(0, config.num_actions, (steps, size, config.num_uavs))
            best = {'today': np.inf, 'previous': np.inf}
            for _ in range(repeats):  # interleaved, best of repeats
                for name, module in (('today', world_kernel), ('previous', previous)):
                    seconds, rewards = run_kernel(module, config, size, actions, 1)
                    best[name] = min(best[name], seconds / steps)
                    if name == 'today':
                        today_rewards = rewards
                    elif not np.allclose(rewards, today_rewards, rtol=1e-12, atol=1e-12):
                        raise SystemExit(f"uav_bench world: {revision}'s kernel and today's "
                                         f'differ at B={size}')
            key = str(size)
            result['steps_per_s'][key] = size / best['today']
            result['previous_steps_per_s'][key] = size / best['previous']
            result['ratio'][key] = best['previous'] / best['today']
            print(f'{size:>6} {result["steps_per_s"][key]:>18,.0f} '
                  f'{result["previous_steps_per_s"][key]:>24,.0f} '
                  f'{result["ratio"][key]:>14.2f}x')
    return result


VARIANTS = {'numba': ('numba', None), 'numba_1': ('numba', 1), 'numpy': ('numpy', None)}
"""The compiled world on its default threads, on one thread, and the numpy reference."""


def parser():
    """Return the command line's parser."""
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument('--sizes', type=int, nargs='+', default=[1, 16, 256, 1024])
    p.add_argument('--env-steps', type=int, default=30000,
                   help='env-steps per measurement of a batched world (B x T)')
    p.add_argument('--naive-env-steps', type=int, default=3000,
                   help='env-steps per measurement of the naive loop')
    p.add_argument('--repeats', type=int, default=3, help='best of this many')
    p.add_argument('--previous', metavar='REV',
                   help="also time git revision REV's compiled kernel against today's")
    p.add_argument('--previous-repeats', type=int, default=7,
                   help='best of this many for --previous')
    p.add_argument('--json', type=Path)
    return p


def best_seconds(config, size, actions, naive_steps, repeats):
    """
    Return the best seconds per step of every variant and of the naive loop at one B.

    Interleaved, so all see the same machine state. :raises ValueError: naming the two
    that differ, if the variants' rewards are not the same.
    """
    steps = len(actions)
    best = dict.fromkeys((*VARIANTS, 'naive'), np.inf)
    rewards = {}
    for _ in range(repeats):
        for kernel in VARIANTS:
            seconds, rewards[kernel] = run_batched(config, size, actions, 1, *VARIANTS[kernel])
            best[kernel] = min(best[kernel], seconds / steps)
        seconds, rewards['naive'] = run_naive(config, size, actions[:naive_steps], seed=1)
        best['naive'] = min(best['naive'], seconds / naive_steps)
    if not np.array_equal(rewards['numba'], rewards['numba_1']):
        raise ValueError(f'the compiled world on threads and on one thread differ at B={size}')
    for name, other in (('compiled', rewards['numba']), ('naive', rewards['naive'])):
        if not np.allclose(rewards['numpy'][:len(other)], other, rtol=1e-12, atol=1e-12):
            raise ValueError(f'the {name} and numpy results differ at B={size}')
    return best


def measure(args, config, rng):
    """Time every B of ``args.sizes``; print the table's rows; return the result."""
    names = ('steps_per_s', 'threads', 'one_thread_steps_per_s', 'threads_vs_one',
             'numpy_steps_per_s', 'naive_steps_per_s', 'ratio_vs_naive', 'compiled_vs_numpy')
    result = {name: {} for name in names}
    print(f'{"B":>6} {"compiled env-steps/s":>21} {"threads":>8} {"1 thread":>10} '
          f'{"thr/1":>6} {"numpy env-steps/s":>18} '
          f'{"compiled/numpy":>15} {"naive env-steps/s":>18} {"compiled/naive":>15}')
    for size in args.sizes:
        steps = max(20, args.env_steps // size)
        actions = rng.integers(0, config.num_actions, (steps, size, config.num_uavs))
        best = best_seconds(config, size, actions, max(3, args.naive_env_steps // size),
                            args.repeats)
        row = {'steps_per_s': size / best['numba'],
               'threads': RelayWorld(config, size, kernel='numba').threads,
               'one_thread_steps_per_s': size / best['numba_1'],
               'threads_vs_one': best['numba_1'] / best['numba'],
               'numpy_steps_per_s': size / best['numpy'],
               'naive_steps_per_s': size / best['naive'],
               'ratio_vs_naive': best['naive'] / best['numba'],
               'compiled_vs_numpy': best['numpy'] / best['numba']}
        for name, value in row.items():
            result[name][str(size)] = value
        print(f'{size:>6} {row["steps_per_s"]:>21,.0f} {row["threads"]:>8} '
              f'{row["one_thread_steps_per_s"]:>10,.0f} {row["threads_vs_one"]:>5.2f}x '
              f'{row["numpy_steps_per_s"]:>18,.0f} {row["compiled_vs_numpy"]:>14.1f}x '
              f'{row["naive_steps_per_s"]:>18,.0f} {row["ratio_vs_naive"]:>14.1f}x')
        if size == 1:
            print(f'       B = 1: {best["numba"] * 1e6:.0f} us per step compiled, '
                  f'{best["numpy"] * 1e6:.0f} us numpy')
    if '1' in result['steps_per_s']:
        result['us_per_step_b1'] = 1e6 / result['steps_per_s']['1']
        result['numpy_us_per_step_b1'] = 1e6 / result['numpy_steps_per_s']['1']
    return result


def world_checks(result):
    """Return the world's targets measured: B = 1 <= 60 us, B = 256 >= 400,000 and 40x."""
    checks = {}
    if 'us_per_step_b1' in result:
        checks['B = 1 <= 60 us per step'] = result['us_per_step_b1'] <= 60
    if '256' in result['steps_per_s']:
        checks['B = 256 >= 400,000 env-steps/s'] = result['steps_per_s']['256'] >= 400000
        checks['B = 256 >= 40x the naive loop'] = result['ratio_vs_naive']['256'] >= 40
    return checks


def main(argv=None):
    """Measure, print a table, check the targets, write the JSON."""
    args = parser().parse_args(argv)
    config = WorldConfig()
    rng = np.random.default_rng(0)
    run_batched(config, 2, rng.integers(0, config.num_actions, (5, 2, config.num_uavs)), 0,
                'numba')  # compile (or load the cache) outside the timings
    try:
        result = measure(args, config, rng)
    except ValueError as error:
        print(f'uav_bench world: {error}', file=sys.stderr)
        return 1
    result['checks'] = world_checks(result)
    for name, ok in result['checks'].items():
        print(f'uav_bench world: {name}: {"met" if ok else "MISSED"}')
    if args.previous:
        result['previous'] = compare_previous(config, args.sizes, args.env_steps,
                                              args.previous_repeats, args.previous, rng)
    write_json(args.json, result)
    return 0


if __name__ == '__main__':
    sys.exit(main())
