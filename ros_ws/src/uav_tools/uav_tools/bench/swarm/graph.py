"""
Parts 1 and 2 (``--only graph``): execute missions through the graph beside in-process.

For each B of ``--sizes``: ``uav_swarm execute`` through the real graph (ticks/s,
env-steps/s, the p50 / p99 tick, start-up, the simulator's tick phases) and the same B and
S in this process (``RelayWorld`` stepped by the same greedy actors), with the tick targets.
"""

import os

from uav_common.swarm_config import SwarmConfig
from uav_relay_sim.tick_phases import format_summary
from uav_tools.bench.swarm.missions import (graph_mission, inprocess_world, load_policy,
                                            steps_for)
from uav_tools.harness import target, verdict, write_json

GRAPH_KEYS = ('ticks_per_s', 'env_steps_per_s', 'tick_ms_p50', 'tick_ms_p99', 'wall_s',
              'startup_s', 'launcher_s', 'fallbacks', 'steady_ticks_per_s', 'tick_phases_ms')
"""What each graph mission's numbers give the result, per B."""
RESULT_KEYS = ('ticks_per_s', 'env_steps_per_s', 'tick_ms_p50', 'tick_ms_p99',
               'inprocess_env_steps_per_s', 'steps', 'wall_s', 'startup_s', 'launcher_s',
               'fallbacks', 'steady_ticks_per_s', 'tick_phases_ms')
"""The result's figures per B, in the order they are written."""


def print_mission(size, steps, graph, inproc):
    """Print one B's graph mission and in-process figure."""
    steady = graph['steady_ticks_per_s']
    print(f'graph B={size} S={steps}: {graph["ticks_per_s"]:,.0f} ticks/s, '
          f'{graph["env_steps_per_s"]:,.0f} env-steps/s, p50 {graph["tick_ms_p50"]:.2f} ms,'
          f' p99 {graph["tick_ms_p99"]:.2f} ms ({graph["wall_s"]:.1f} s of ticks, steady '
          + (f'{steady:,.0f}' if steady else '?')
          + f' ticks/s after the first window, '
          f'launcher {graph["launcher_s"]:.1f} s, {graph["fallbacks"]} fallbacks); '
          f'in-process {inproc:,.0f} env-steps/s', flush=True)
    print("  where its simulator's tick went (median ms, wall / CPU): "
          + format_summary(graph['tick_phases_ms']), flush=True)


def measure_graph(args, root):
    """Fly every B of ``args.sizes`` through the graph and in-process; return the result."""
    _, policy, world_config = load_policy(args.checkpoint)
    result = {name: {} for name in RESULT_KEYS}
    # The missions fly the shipped swarm section: say which node scheduling they ran under.
    result['swarm_scheduling'] = SwarmConfig().scheduling
    for size in args.sizes:
        steps = steps_for(size, args.quick)
        graph = graph_mission(root, args.checkpoint, size, steps)
        inproc = inprocess_world(policy, world_config, size, steps)
        key = str(size)
        for name in GRAPH_KEYS:
            result[name][key] = graph[name]
        result['inprocess_env_steps_per_s'][key] = inproc
        result['steps'][key] = steps
        print_mission(size, steps, graph, inproc)
    return result


def graph_targets(result):
    """Return the targets of the graph's ticks (parts 1 and 2)."""
    ticks, p99 = result['ticks_per_s'].get('1'), result['tick_ms_p99'].get('1')
    env64 = result['env_steps_per_s'].get('64')
    env256 = result['env_steps_per_s'].get('256')
    inproc256 = result['inprocess_env_steps_per_s'].get('256')
    ratio256 = env256 / inproc256 if env256 and inproc256 else None
    return {
        'b1_ticks_per_s': target('B=1 >= 250 ticks/s', ticks, lambda v: v >= 250),
        'b1_tick_ms_p99': target('B=1 p99 tick <= 10 ms', p99, lambda v: v <= 10),
        'b64_env_steps_per_s': target('B=64 >= 10,000 env-steps/s', env64,
                                      lambda v: v >= 10_000),
        # The tighter ones of a 2-core host (their keys end in _14).
        'b1_ticks_per_s_14': target('B=1 >= 400 ticks/s', ticks, lambda v: v >= 400),
        'b1_tick_ms_p99_14': target('B=1 p99 tick <= 5 ms', p99, lambda v: v <= 5),
        'b64_env_steps_per_s_14': target('B=64 >= 20,000 env-steps/s', env64,
                                         lambda v: v >= 20_000),
        'b256_env_steps_per_s_14': target('B=256 >= 60,000 env-steps/s', env256,
                                          lambda v: v >= 60_000),
        'b256_graph_ratio_14': target('graph / in-process at B=256 >= 0.6', ratio256,
                                      lambda v: v >= 0.6),
    }


def report_graph(args, result):
    """Print and write what ``--only graph`` measured, with the tick targets."""
    result['targets'] = graph_targets(result)
    result['settings'] = {'quick': args.quick, 'checkpoint': str(args.checkpoint),
                          'world_kernel': os.environ.get('UAV_WORLD_KERNEL', 'numpy')}
    for value in result['targets'].values():
        shown = '-' if value['value'] is None else f'{value["value"]:,.2f}'
        print(f'uav_bench swarm: {value["target"]}: {shown}: {verdict(value["met"])}')
    write_json(args.json, result)
    return 0


def run(args, root):
    """``--only graph``: parts 1 and 2 alone, with the graph's tick targets."""
    return report_graph(args, measure_graph(args, root))
