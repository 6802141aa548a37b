"""
Parts 3 and 4 of the whole run: the weight push's latency, online training either way.

3. One short ``uav_swarm train`` run; for each weight version >= 2 the time from the
   trainer's publish to the first action flown with it.
4. ``uav_swarm train`` against ``uav_train`` at the same budget and update ratio, an
   evaluation only at the end: graph (the simulator's "graph connected" to the trainer's
   "training done") against the in-process loop's ``wall_s``.
"""

import statistics

import numpy as np
from uav_tools.bench.swarm.missions import (graph_training, inprocess_training,
                                            training_budget, weight_push)


def push_latency(root, quick):
    """Part 3: return the weight push's latencies and their median, p90 and max."""
    latencies, push_settings = weight_push(root, quick)
    push = {'count': len(latencies), 'settings': push_settings, 'all_ms': latencies}
    if latencies:
        push.update(median_ms=statistics.median(latencies),
                    p90_ms=float(np.percentile(latencies, 90)), max_ms=max(latencies))
        print(f'weight push: {len(latencies)} versions, median {push["median_ms"]:.1f} ms, '
              f'p90 {push["p90_ms"]:.1f} ms, max {push["max_ms"]:.1f} ms', flush=True)
    else:
        print('weight push: no version >= 2 was flown', flush=True)
    return push


def online_training(root, size, quick):
    """Part 4: train through the graph and in-process at one budget; return both."""
    steps, settings = training_budget(size, quick)
    graph = graph_training(root, size, steps, settings)
    print(f'online training through the graph, B={size} S={steps}: '
          + (f'{graph["wall_s"]:.1f} s' if graph['wall_s'] else '? s')
          + f' connected -> last update ({graph["ticks_s"]:.1f} s of ticks, '
          f'{graph["total_s"]:.1f} s launcher, {graph["updates"]} updates)', flush=True)
    inproc = inprocess_training(root, size, steps, settings)
    print(f'in-process training (uav_train), same budget: {inproc["wall_s"]:.1f} s loop '
          f'({inproc["total_s"]:.1f} s process, {inproc["updates"]} updates)', flush=True)
    return {
        'graph_wall_s': graph['wall_s'], 'graph_ticks_s': graph['ticks_s'],
        'graph_total_s': graph['total_s'], 'graph_updates': graph['updates'],
        'inprocess_wall_s': inproc['wall_s'], 'inprocess_total_s': inproc['total_s'],
        'inprocess_updates': inproc['updates'],
        'ratio': graph['wall_s'] / inproc['wall_s'] if graph['wall_s'] else None,
        'settings': {'num_worlds': size, 'mission_steps': steps, 'env_steps': size * steps,
                     **settings, 'inprocess': {'training.eval_every': 10 * size * steps,
                                               'training.eval_episodes': 1}},
    }
