"""
Part 9 (``--only threads``): the compiled world's threads.

Execute missions at B = ``--threads-size`` on the compiled world, its blocks shared by the
default threads (``RelayWorld.threads``) against one thread (``UAV_WORLD_THREADS=1``),
alternated (ABBA); ticks/s of each and the ratio of their medians.
"""

import statistics

from uav_common.world_config import load_world_config
from uav_relay_sim.world import RelayWorld
from uav_tools.bench.swarm.missions import alternated, COMPILED, steps_for
from uav_tools.harness import write_json


def threads_cost(root, checkpoint, size, pairs, quick):
    """Fly the compiled world at B = ``size`` on its default threads and on one, alternated."""
    missions = alternated(root, checkpoint, size, pairs, quick, {
        'default': (COMPILED, ()), 'one': ({**COMPILED, 'UAV_WORLD_THREADS': '1'}, ())},
        'threads')
    runs = {label: [m['ticks_per_s'] for m in values] for label, values in missions.items()}
    medians = {label: statistics.median(values) for label, values in runs.items()}
    threads = RelayWorld(load_world_config(), size, kernel='numba').threads
    return {'size': size, 'steps': steps_for(size, quick), 'pairs': pairs,
            'default_threads': threads,
            'ticks_per_s_default': runs['default'], 'ticks_per_s_one_thread': runs['one'],
            'env_steps_per_s_default_median': medians['default'] * size,
            'env_steps_per_s_one_thread_median': medians['one'] * size,
            'ratio_default_vs_one': medians['default'] / medians['one'],
            'pair_ratios': [a / b for a, b in zip(runs['default'], runs['one'])]}


def report_threads(args, result):
    """Print and write what ``--only threads`` measured."""
    print(f'uav_bench swarm: B={result["size"]} on {result["default_threads"]} world threads: '
          f'{result["env_steps_per_s_default_median"]:,.0f} env-steps/s (median), on one: '
          f'{result["env_steps_per_s_one_thread_median"]:,.0f}; ratio '
          f'{result["ratio_default_vs_one"]:.2f}x (pairs '
          + ', '.join(f'{r:.2f}' for r in result['pair_ratios']) + ')')
    write_json(args.json, {'threads': result})
    return 0


def run(args, root):
    """``--only threads``: part 9 alone."""
    return report_threads(args, threads_cost(root, args.checkpoint, args.threads_size,
                                             args.threads_pairs, args.quick))
