"""
Part 10 (``--only sched``): the nodes' scheduling policy.

Execute missions on the compiled world at each of ``--sched-sizes`` with
``swarm.scheduling=batch`` (the default: agents, trainer and recorder under SCHED_BATCH)
against ``normal``, alternated (ABBA); per B the median of the pair ratios with its interval
and the simulator's median tick phases; then a recorded B = 64 mission, the online training
of part 4 and the weight push of part 3 under each policy, alternated.
"""

import statistics

from uav_tools.bench.swarm.missions import (alternated, COMPILED, graph_training, steps_for,
                                            training_budget, weight_push)
from uav_tools.harness import ab_order, paired_ratio_ci, write_json

POLICIES = ('batch', 'normal')
"""``swarm.scheduling``'s two values, in the order of a pair's first run."""


def policy_missions(root, checkpoint, size, pairs, quick, part, extra=()):
    """Fly B = ``size`` execute missions under each policy, alternated; return their runs."""
    return alternated(root, checkpoint, size, pairs, quick, {
        policy: (COMPILED, (*extra, '--set', f'swarm.scheduling={policy}'))
        for policy in POLICIES}, part)


def size_row(missions, size, quick):
    """
    Return one B's figures: every run's ticks/s, the pair ratio, the median phases.

    The phases are the median over the runs that timed them (a short one may not): the
    observations' wall time is where a preempted simulator shows.
    """
    rates = {label: [m['ticks_per_s'] for m in values] for label, values in missions.items()}
    median, interval = paired_ratio_ci(rates['batch'], rates['normal'])
    phases = {}
    for label, values in missions.items():
        timed = [m['tick_phases_ms'] for m in values if m.get('tick_phases_ms')]
        if timed:
            phases[label] = {phase: statistics.median(t[phase]['wall_ms_p50'] for t in timed)
                             for phase in timed[0]}
    return {'steps': steps_for(size, quick),
            'ticks_per_s_batch': rates['batch'], 'ticks_per_s_normal': rates['normal'],
            'env_steps_per_s_batch_median': statistics.median(rates['batch']) * size,
            'env_steps_per_s_normal_median': statistics.median(rates['normal']) * size,
            'pair_ratio_median': median, 'pair_ratio_ci95': interval,
            'phase_wall_ms_p50': phases}


def recorded_row(recorded):
    """Return the recorded B = 64 missions' figures (the recorder yields too)."""
    rates = {label: [m['ticks_per_s'] for m in values] for label, values in recorded.items()}
    return {'ticks_per_s_batch': rates['batch'], 'ticks_per_s_normal': rates['normal'],
            'tick_ms_p50_batch': [m['tick_ms_p50'] for m in recorded['batch']],
            'tick_ms_p50_normal': [m['tick_ms_p50'] for m in recorded['normal']],
            'pair_ratio': paired_ratio_ci(rates['batch'], rates['normal'])}


def training_row(root, train_worlds, pairs, quick):
    """Return what else the policy could slow: online training and the weight push."""
    steps, settings = training_budget(train_worlds, quick)
    training = {'batch': [], 'normal': []}
    push = {'batch': [], 'normal': []}
    for pair in range(pairs):
        for policy in ab_order(pair, POLICIES):
            run = graph_training(root, train_worlds, steps,
                                 {**settings, 'swarm.scheduling': policy},
                                 name=f'sched_train_{policy}_{pair}')
            training[policy].append(run['wall_s'])
            latencies, _ = weight_push(root, quick, name=f'sched_weights_{policy}_{pair}',
                                       extra=('--set', f'swarm.scheduling={policy}'))
            push[policy].append(statistics.median(latencies) if latencies else None)
            print(f'sched: training B={train_worlds} {policy}, run {pair + 1}/{pairs}: '
                  f'{run["wall_s"] or float("nan"):.1f} s connected -> last update; weight push '
                  f'{push[policy][-1] or float("nan"):.0f} ms', flush=True)
    timed = [(a, b) for a, b in zip(training['batch'], training['normal']) if a and b]
    return {'num_worlds': train_worlds, 'mission_steps': steps,
            'wall_s_batch': training['batch'], 'wall_s_normal': training['normal'],
            'pair_ratio': paired_ratio_ci(*zip(*timed)) if timed else (None, None),
            'weight_push_ms_batch': push['batch'], 'weight_push_ms_normal': push['normal']}


def sched_cost(root, checkpoint, sizes, pairs, quick, train_worlds):
    """
    Fly the agents, trainer and recorder under SCHED_BATCH and under SCHED_OTHER.

    Alternated per B, both on the compiled world (as the graph part's figures are quoted);
    then a recorded B = 64 mission, the online training and the weight push under each
    policy, alternated.
    """
    result = {'pairs': pairs, 'sizes': {}}
    for size in sizes:
        missions = policy_missions(root, checkpoint, size, pairs, quick, 'sched')
        result['sizes'][str(size)] = size_row(missions, size, quick)
    result['recorded_b64'] = recorded_row(policy_missions(
        root, checkpoint, 64, pairs, quick, 'sched_record', ('--record',)))
    result['training'] = training_row(root, train_worlds, pairs, quick)
    return result


def report_sched(args, result):
    """Print and write what ``--only sched`` measured."""
    for size, row in result['sizes'].items():
        interval = row['pair_ratio_ci95']
        phases = row['phase_wall_ms_p50']
        print(f'uav_bench swarm: B={size} SCHED_BATCH '
              f'{row["env_steps_per_s_batch_median"]:,.0f} env-steps/s (median), default '
              f'policy {row["env_steps_per_s_normal_median"]:,.0f}; pair ratio '
              f'{row["pair_ratio_median"]:.2f}x'
              + (f' (95 % {interval[0]:.2f}-{interval[1]:.2f})' if interval else '')
              + ''.join(f'; {label} phases '
                        + ', '.join(f'{k} {v:.2f}' for k, v in values.items())
                        for label, values in phases.items()))
    recorded = result['recorded_b64']
    ratio, interval = recorded['pair_ratio']
    print(f'uav_bench swarm: recorded B=64 SCHED_BATCH / default policy: pair ratio {ratio:.2f}x'
          + (f' (95 % {interval[0]:.2f}-{interval[1]:.2f})' if interval else '')
          + '; tick p50 ms batch ' + ', '.join(f'{v:.2f}' for v in recorded['tick_ms_p50_batch'])
          + ', default ' + ', '.join(f'{v:.2f}' for v in recorded['tick_ms_p50_normal']))
    training = result['training']
    ratio, interval = training['pair_ratio']
    print(f'uav_bench swarm: online training B={training["num_worlds"]} connected -> last update, '
          f'SCHED_BATCH / default policy: pair ratio '
          + (f'{ratio:.2f}x' if ratio is not None else '? (a run without its timing)')
          + (f' (95 % {interval[0]:.2f}-{interval[1]:.2f})' if interval else '')
          + '; weight push median ms batch '
          + ', '.join(f'{v:.0f}' for v in training['weight_push_ms_batch'] if v is not None)
          + ', default ' + ', '.join(f'{v:.0f}' for v in training['weight_push_ms_normal']
                                     if v is not None))
    write_json(args.json, {'sched': result})
    return 0


def run(args, root):
    """``--only sched``: part 10 alone."""
    return report_sched(args, sched_cost(root, args.checkpoint, args.sched_sizes,
                                         args.sched_pairs, args.quick, args.train_worlds))
