"""
Part 8 (``--only baseline``, or with ``--baseline REF``): this checkout against commit REF.

REF is checked out in a git worktree and built there (``baseline_tree.Baseline``); per
pair of alternated runs (ABBA) each tree flies B = 1 and B = 64 execute missions, a
recorded B = 64 mission, the weight-push run and the online training; medians and the
ratios this / REF, with the recording's cost as recorded / unrecorded B = 64 tick rate.
"""

import statistics

from uav_tools.bench.swarm.baseline_tree import Baseline
from uav_tools.bench.swarm.missions import (graph_mission, graph_training, report_part,
                                            steps_for, training_budget, weight_push)
from uav_tools.harness import ab_order, BenchError, target


BASELINE_SIZES = (1, 64)


def tree_run(root, checkpoint, tree, name, pair, quick):
    """
    Fly one tree's runs of one pair; return their figures.

    Execute missions at B = 1 and 64, B = 64 recorded (``--record``), a weight-push train
    run (part 3) and online training through the graph at B = 64 (part 4's settings).
    """
    run = {}
    for worlds in BASELINE_SIZES:
        run[f'b{worlds}_ticks_per_s'] = graph_mission(
            root, checkpoint, worlds, steps_for(worlds, quick),
            name=f'{name}_b{worlds}_{pair}', tree=tree)['ticks_per_s']
    recorded = graph_mission(root, checkpoint, 64, steps_for(64, quick),
                             extra=['--record'], name=f'{name}_b64_record_{pair}', tree=tree)
    run['b64_recorded_ticks_per_s'] = recorded['ticks_per_s']
    latencies, _ = weight_push(root, quick, name=f'{name}_weights_{pair}', tree=tree)
    run['weight_push_ms'] = statistics.median(latencies) if latencies else None
    steps, settings = training_budget(64, quick)
    run['training_wall_s'] = graph_training(root, 64, steps, settings,
                                            name=f'{name}_train_{pair}', tree=tree)['wall_s']
    return run


def median(values):
    """Return the median of the values measured (None: e.g. no weight version >= 2 flown)."""
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def baseline_cost(root, checkpoint, ref, pairs, quick):
    """
    Measure this checkout against commit ``ref`` side by side, alternated (ABBA).

    Per pair and tree ``tree_run``'s runs. Returns the runs, the medians and the ratios
    this / baseline.
    """
    baseline = Baseline(ref, root)
    trees = {'this': None, 'baseline': baseline}
    runs = {name: [] for name in trees}
    try:
        for pair in range(pairs):
            for name in ab_order(pair, trees):
                tree = trees[name]
                runs[name].append(tree_run(root, checkpoint, tree, name, pair, quick))
                print(f'baseline: {name} ({baseline.commit if tree else "HEAD"}), pair '
                      f'{pair + 1}/{pairs}: ' + ', '.join(
                          f'{k} {v:.1f}' for k, v in runs[name][-1].items() if v is not None),
                      flush=True)
    finally:
        baseline.remove()
    medians = {name: {key: median(r[key] for r in rs) for key in rs[0]}
               for name, rs in runs.items()}
    for m in medians.values():  # the recording's cost: recorded B = 64 over unrecorded
        m['recording_ratio'] = m['b64_recorded_ticks_per_s'] / m['b64_ticks_per_s']
    ratios = {key: (medians['this'][key] / medians['baseline'][key]
                    if medians['this'][key] and medians['baseline'][key] else None)
              for key in medians['this']}
    return {'ref': ref, 'commit': baseline.commit, 'pairs': pairs, 'runs': runs,
            'median': medians, 'ratio_this_to_baseline': ratios}


def baseline_lines(result):
    """Return the printed lines of the baseline comparison."""
    lines = [f'baseline: this checkout against {result["ref"]} ({result["commit"]}), '
             f'medians of {result["pairs"]} alternated runs each:']
    for key, ratio in result['ratio_this_to_baseline'].items():
        this, base = result['median']['this'][key], result['median']['baseline'][key]
        text = (f'{this:10.3f} vs {base:10.3f}: {ratio:.3f}x' if ratio is not None
                else f'{this} vs {base}: -')
        lines.append(f'  {key:26s} {text}')
    return lines


def baseline_targets(result):
    """Return the "nothing else slows down" checks (within 10 % of the baseline)."""
    ratio = result['ratio_this_to_baseline']
    return {
        'recording_cost': target('recorded / unrecorded B = 64 tick rate within 10 % of the '
                                 "baseline's", ratio['recording_ratio'], lambda v: v >= 0.9),
        'weight_push': target("weight-push latency <= 1.1x the baseline's",
                              ratio['weight_push_ms'], lambda v: v <= 1.1),
        'online_training': target("online training wall <= 1.1x the baseline's",
                                  ratio['training_wall_s'], lambda v: v <= 1.1),
    }


def report_baseline(args, result):
    """Print and write the baseline part alone (``--only baseline``)."""
    return report_part(args, 'baseline', result, baseline_targets(result),
                       baseline_lines(result))


def run(args, root):
    """``--only baseline``: part 8 alone."""
    if not args.baseline:
        raise BenchError('--only baseline needs --baseline REF')
    return report_baseline(args, baseline_cost(root, args.checkpoint, args.baseline,
                                               args.baseline_pairs, args.quick))
