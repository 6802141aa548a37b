"""
The whole ``uav_bench swarm`` run (no ``--only``): parts 1 to 7, and 8 with ``--baseline``.

Every part's figures in one JSON, every target checked, one table printed.
"""

import torch
from uav_tools.bench.swarm.auth import auth_cost, auth_lines, auth_targets
from uav_tools.bench.swarm.baseline import baseline_cost, baseline_lines, baseline_targets
from uav_tools.bench.swarm.graph import graph_targets, measure_graph
from uav_tools.bench.swarm.missions import load_policy
from uav_tools.bench.swarm.online import online_training, push_latency
from uav_tools.bench.swarm.startup import startup_cost, startup_lines, startup_targets
from uav_tools.harness import target, verdict, write_json


def run(args, root):
    """Run every measurement (progress on stdout); print the table; write the JSON."""
    threads = torch.get_num_threads()
    actors, _, world_config = load_policy(args.checkpoint)
    result = measure_graph(args, root)
    push = push_latency(root, args.quick)
    result['weight_push_ms'] = push.get('median_ms')
    result['weight_push'] = push
    result['training'] = online_training(root, args.train_worlds, args.quick)
    result['auth'] = auth_cost(root, args.checkpoint, actors, world_config, args.auth_pairs,
                               args.quick)
    result['startup'] = startup_cost(root, args.startup_pairs)
    if args.baseline:
        result['baseline'] = baseline_cost(root, args.checkpoint, args.baseline,
                                           args.baseline_pairs, args.quick)
    result['targets'] = check_targets(result)
    result['settings'] = {'quick': args.quick, 'checkpoint': str(args.checkpoint),
                          'training_torch_threads': threads}
    print(table(result))
    write_json(args.json, result)
    return 0


def check_targets(result):
    """Return each target with its value and whether it was met (None: not measured)."""
    return {
        **graph_targets(result),
        'training_ratio': target('online training wall <= 1.5x in-process',
                                 result['training']['ratio'], lambda v: v <= 1.5),
        **auth_targets(result['auth']),
        **startup_targets(result['startup']),
        **(baseline_targets(result['baseline']) if 'baseline' in result else {}),
    }


def table(result):
    """Return the printed summary of the whole run."""
    lines = [f'{"B":>4} {"S":>5} {"ticks/s":>8} {"steady":>7} {"env-steps/s":>12} {"p50 ms":>7} '
             f'{"p99 ms":>7} {"in-process env-steps/s":>23} {"graph/in-proc":>13} '
             f'{"startup s":>9}']
    for key in result['ticks_per_s']:
        graph, inproc = result['env_steps_per_s'][key], result['inprocess_env_steps_per_s'][key]
        startup, steady = result['startup_s'][key], result['steady_ticks_per_s'][key]
        lines.append(f'{key:>4} {result["steps"][key]:>5} {result["ticks_per_s"][key]:>8,.0f} '
                     + (f'{steady:>7,.0f} ' if steady is not None else f'{"?":>7} ')
                     + f'{graph:>12,.0f} {result["tick_ms_p50"][key]:>7.2f} '
                     f'{result["tick_ms_p99"][key]:>7.2f} {inproc:>23,.0f} '
                     f'{graph / inproc:>12.2f}x '
                     + (f'{startup:>9.1f}' if startup is not None else f'{"?":>9}'))
    push = result['weight_push']
    if push['count']:
        lines.append(f'weight push (publish -> first action flown, {push["count"]} versions): '
                     f'median {result["weight_push_ms"]:.1f} ms, p90 {push["p90_ms"]:.1f} ms, '
                     f'max {push["max_ms"]:.1f} ms')
    training = result['training']
    settings = training['settings']
    lines.append(f'online training B={settings["num_worlds"]} S={settings["mission_steps"]} '
                 f'({settings["env_steps"]} env steps): graph '
                 + (f'{training["graph_wall_s"]:.1f} s' if training['graph_wall_s'] else '?')
                 + f' (ticks {training["graph_ticks_s"]:.1f} s, launcher '
                 f'{training["graph_total_s"]:.1f} s, {training["graph_updates"]} updates) vs '
                 f'in-process {training["inprocess_wall_s"]:.1f} s (process '
                 f'{training["inprocess_total_s"]:.1f} s, {training["inprocess_updates"]} '
                 'updates): ratio '
                 + (f'{training["ratio"]:.2f}x' if training['ratio'] else '?'))
    lines += auth_lines(result['auth'])
    lines += startup_lines(result['startup'])
    if 'baseline' in result:
        lines += baseline_lines(result['baseline'])
    for item in result['targets'].values():
        value = item['value']
        lines.append(f'target {item["target"]}: '
                     + (f'{value:,.2f}' if value is not None else '-')
                     + f' -> {verdict(item["met"])}')
    return '\n'.join(lines)
