"""
Every heuristic and the planner reference on every named scenario, on the same episodes.

    uav_results scenarios --episodes 32 --seed 5000 --out docs/runs/scenarios

For each scenario (``uav_common.scenarios``; ``--scenarios a,b`` for some) every baseline
and the ``planner`` reference fly the same ``--episodes`` episodes of ``--seed``; so does a
trained policy where one exists for that scenario: ``models/<scenario>.pt``, and for
``paper`` the released ``models/ctde_default.pt`` (each flown greedily, with the world it
was trained in under the scenario, as ``uav_evaluate`` does). Writes into ``--out``:
``scenario_table.json`` (every metric, mean and 95 % CI over the episodes),
``scenario_table.md`` (throughput and collision-risk penalty, mean ± 95 % CI, and
throughput over safe_greedy's) and ``scenario_table.png`` (grouped bars of throughput with
the CIs). The planner uses global knowledge and the world as its model: a reference, not a
baseline.
"""

import argparse
import json
from pathlib import Path
import sys
import time

import matplotlib
matplotlib.use('Agg')  # files only
import matplotlib.pyplot as plt  # noqa: E402,I100
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402
from uav_agent.baselines import BASELINES, make_baseline  # noqa: E402
from uav_agent.planner import PLANNER_NAME, PlannerPolicy  # noqa: E402
from uav_common.registry import resolve_sections  # noqa: E402
from uav_common.scenarios import (  # noqa: E402
    scenario_description, scenario_names, trained_layer)
from uav_relay_sim.evaluation import evaluate  # noqa: E402
from uav_tools.harness import REPO  # noqa: E402
from uav_trainer.policy_file import GreedyActorPolicy, load_actors  # noqa: E402

MODELS = REPO / 'models'
REFERENCE = 'safe_greedy'


def trained_policy(scenario):
    """Return ``(label, path)`` of the trained policy for ``scenario``, or None."""
    path = MODELS / ('ctde_default.pt' if scenario == 'paper' else f'{scenario}.pt')
    return ('ctde', path) if path.is_file() else None


def policies_for(scenario):
    """Return the world config and ``[(name, policy)]`` flown on ``scenario``."""
    sections = resolve_sections([], scenario=scenario)
    world = sections['world']
    chosen = [(name, make_baseline(name, world, sections['baselines'], seed=0))
              for name in BASELINES]
    chosen.append((f'{PLANNER_NAME} (reference)', PlannerPolicy(world, sections['baselines'])))
    trained = trained_policy(scenario)
    if trained is not None:
        label, path = trained
        actors, trained_world = load_actors(path)
        own = resolve_sections([], scenario=scenario,
                               base=trained_layer(trained_world, scenario))['world']
        if (own.num_uavs, own.obs_dim) == (actors.num_agents, actors.obs_dim):
            chosen.insert(0, (label, (GreedyActorPolicy(actors), own)))
        else:
            print(f'scenario_table: {path.name} does not fit {scenario} '
                  f'({actors.num_agents} UAVs, {actors.obs_dim} inputs): left out',
                  file=sys.stderr)
    return world, chosen


def policy_names(results):
    """Return every policy of the results: trained ones first, then as flown."""
    names = list(dict.fromkeys(n for rows in results.values() for n in rows))
    return sorted(names, key=lambda name: not name.startswith('ctde'))


def cell(result, key):
    """Return 'mean ± ci' of one metric."""
    value = result[key]
    return f'{value["mean"]:.3f}' + (f' ± {value["ci95"]:.3f}' if value['ci95'] else '')


def markdown(results, episodes, seed):
    """Return the Markdown tables (throughput, collision penalty) of every scenario."""
    names = policy_names(results)
    lines = [f'Held-out episodes: {episodes} per scenario, seed {seed}; mean ± 95 % CI over '
             f"the episodes; (x) = throughput over {REFERENCE}'s.", '']
    for key, title in (('throughput_mbps', 'Throughput (Mbit/s)'),
                       ('collision_penalty', 'Collision-risk penalty P_col')):
        lines += [f'**{title}**', '', '| scenario | ' + ' | '.join(names) + ' |',
                  '|---' * (len(names) + 1) + '|']
        for scenario, rows in results.items():
            cells = []
            for name in names:
                if name not in rows:
                    cells.append('-')
                    continue
                text = cell(rows[name], key)
                if key == 'throughput_mbps':
                    ratio = (rows[name][key]['mean']
                             / max(rows[REFERENCE][key]['mean'], 1e-12))
                    text += f' ({ratio:.2f}x)'
                cells.append(text)
            lines.append(f'| {scenario} | ' + ' | '.join(cells) + ' |')
        lines.append('')
    lines += ['`ctde`: the trained policy of the scenario, flown greedily: '
              + ', '.join(f'`{s}`: `models/{trained_policy(s)[1].name}`' for s in results
                          if trained_policy(s)) + '; `-`: none trained for it.', '',
              'Scenarios:', '']
    lines += [f'- `{s}`: {scenario_description(s)}' for s in results]
    return '\n'.join(lines) + '\n'


def bar_chart(results, path):
    """Write grouped bars of throughput (with 95 % CIs) per scenario and policy."""
    names = policy_names(results)
    scenarios = list(results)
    width = 0.8 / len(names)
    fig, ax = plt.subplots(figsize=(max(8.0, 1.5 * len(scenarios)), 4.2))
    x = np.arange(len(scenarios))
    for k, name in enumerate(names):
        means = [results[s][name]['throughput_mbps']['mean'] if name in results[s]
                 else np.nan for s in scenarios]
        cis = [(results[s][name]['throughput_mbps']['ci95'] or 0) if name in results[s]
               else 0 for s in scenarios]
        hatch = '//' if name.startswith(PLANNER_NAME) else None
        ax.bar(x - 0.4 + (k + 0.5) * width, means, width, yerr=cis, capsize=2, label=name,
               hatch=hatch, edgecolor='0.3', linewidth=0.4)
    ax.set_xticks(x, scenarios)
    ax.set(ylabel='throughput (Mbit/s)',
           title='Every policy on every scenario, same held-out episodes (planner: hatched)')
    ax.grid(axis='y', alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    """Evaluate every policy on every scenario; write the JSON, Markdown and PNG."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--episodes', type=int, default=32)
    parser.add_argument('--seed', type=int, default=5000, help='evaluation seed (held out)')
    parser.add_argument('--worlds', type=int, default=32, help='episodes flown side by side')
    parser.add_argument('--scenarios', help='comma-separated names (default: every one)')
    parser.add_argument('--out', type=Path, default=REPO / 'docs' / 'runs' / 'scenarios')
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.worlds < 1:
        parser.error('--episodes and --worlds must be >= 1')
    known = scenario_names()
    scenarios = args.scenarios.split(',') if args.scenarios else sorted(
        known, key=lambda name: (name != 'paper', name))  # the paper's first
    unknown = [s for s in scenarios if s not in known]
    if unknown:
        parser.error(f'unknown scenario {unknown[0]!r} (known: {", ".join(known)})')
    plan = {s: policies_for(s) for s in scenarios}
    results, timing = {}, {}
    with tqdm(total=sum(len(p) for _, p in plan.values()), unit='policy', file=sys.stderr,
              desc='scenario_table') as bar:
        for scenario, (world, chosen) in plan.items():
            results[scenario] = {}
            for name, policy in chosen:
                bar.set_postfix_str(f'{scenario}: {name}')
                own_world = world
                if isinstance(policy, tuple):  # a trained policy, in its own world
                    policy, own_world = policy
                start = time.perf_counter()
                _, summary = evaluate(policy, own_world, args.episodes, args.seed,
                                      num_worlds=min(args.worlds, args.episodes))
                timing[f'{scenario}/{name}'] = time.perf_counter() - start
                results[scenario][name] = summary
                bar.update()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'scenario_table.json').write_text(json.dumps(
        {'episodes': args.episodes, 'seed': args.seed, 'results': results,
         'wall_s': timing}, indent=2) + '\n')
    text = markdown(results, args.episodes, args.seed)
    (args.out / 'scenario_table.md').write_text(text)
    bar_chart(results, args.out / 'scenario_table.png')
    print(text)
    print(f'wrote {args.out}/scenario_table.{{json,md,png}}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
