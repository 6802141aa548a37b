"""
Part 11 (``--only training``): training through the graph at a chosen configuration.

Part 4's two trainings with ``--train-config`` files (e.g. the release overlay), at B =
``--train-worlds`` and ``--train-env-steps``, alternated (the order flipping); each pair's
graph / in-process wall ratio and their median (target <= 1.3).
"""

import statistics

from uav_tools.bench.swarm.missions import graph_training, inprocess_training, report_part
from uav_tools.harness import ab_order, target


def training_cost(root, configs, size, env_steps, pairs):
    """
    Online training through the graph against ``uav_train``, alternated, at one budget.

    Each pair trains once each way with the same parameter files, B, budget and seed, the
    order flipping every pair (part 4's settings otherwise: checkpoints only at the end, a
    one-episode evaluation in-process). The simulator paces itself on the trainer as
    shipped (``swarm.trainer_lag_ticks``). Returns every run and the per-pair ratios.
    """
    steps = env_steps // size
    settings = {'training.checkpoint_every': 10 * size * steps}
    runs = []
    for pair in range(pairs):
        run = {}
        for way in ab_order(pair, ('graph', 'inprocess')):
            name = f'training_{way}_{pair}'
            if way == 'graph':
                run[way] = graph_training(root, size, steps, settings, name, configs=configs)
            else:
                run[way] = inprocess_training(root, size, steps, settings, name, configs)
            print(f'training pair {pair + 1}/{pairs}, {way}: {run[way]["wall_s"]:.1f} s, '
                  f'{run[way]["updates"]} updates', flush=True)
        run['ratio'] = run['graph']['wall_s'] / run['inprocess']['wall_s']
        runs.append(run)
    ratios = [r['ratio'] for r in runs]
    return {'configs': [str(c) for c in configs], 'num_worlds': size,
            'env_steps': size * steps, 'runs': runs, 'ratios': ratios,
            'median_ratio': statistics.median(ratios)}


def report_training(args, training):
    """Print and write the training part alone (``--only training``)."""
    configs = ', '.join(training['configs']) or 'the defaults'
    lines = [f'online training, graph / in-process wall at B = {training["num_worlds"]}, '
             f'{training["env_steps"]:,} env steps ({configs}): pairs '
             + ', '.join(f'{r:.2f}' for r in training['ratios'])
             + f'; median {training["median_ratio"]:.2f}']
    targets = {'training_ratio': target('graph / in-process wall <= 1.3',
                                        training['median_ratio'], lambda v: v <= 1.3)}
    return report_part(args, 'training', training, targets, lines)


def run(args, root):
    """``--only training``: part 11 alone."""
    return report_training(args, training_cost(root, args.train_config, args.train_worlds,
                                               args.train_env_steps, args.training_pairs))
