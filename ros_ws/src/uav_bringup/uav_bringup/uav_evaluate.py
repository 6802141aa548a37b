"""
uav_evaluate: fly a policy for E episodes and report the paper's metrics.

    uav_evaluate --policy safe_greedy --episodes 20 --seed 7 --json out.json
    uav_evaluate --policy all --episodes 20 --seed 7 --json all.json
    uav_evaluate --checkpoint models/ctde_default.pt --episodes 20 --seed 7 --json ctde.json
    uav_evaluate --policy all --scenario crowded --episodes 20 --seed 7
    uav_evaluate --policy safe_greedy --episodes 1 --animate safe_greedy.gif

``planner`` is the centralized model-based reference (global knowledge, the world as its
model; ``uav_agent.planner``), not a baseline: ``--policy all`` adds it last, labelled.
Prints a table (mean +- 95 % CI half-width per metric); the JSON holds, per policy,
``{"policy", "episodes", "seed", "<metric>": {"mean": x, "ci95": y}, ...}`` (a list of
those for ``--policy all``). Every policy flies the same episodes (same seed). The world is
the defaults, then the ``--config`` files, then ``--scenario NAME`` (``uav_common.scenarios``);
a checkpoint (a policy file or a training checkpoint) is flown greedily, with the
world it was trained in as the layer under those (with ``--scenario``, only its observation
layout and rewards: the scenario is the world). ``--animate OUT.gif`` draws the first
episode of the (first) policy as an animation (``uav_bringup.mission_plots``).
"""

import argparse
import json
from pathlib import Path
import sys

from tqdm import tqdm
from uav_agent.baselines import BASELINES, make_baseline
from uav_agent.planner import PLANNER_NAME, PlannerPolicy
from uav_common.params import ConfigError
from uav_common.registry import add_config_arguments, resolve_sections
from uav_common.scenarios import identify_scenario, model_misfit, trained_layer
from uav_common.world_config import load_world_config
from uav_relay_sim.episode_metrics import METRIC_KEYS
from uav_relay_sim.evaluation import evaluate, MissionTrace
from uav_trainer.policy_file import GreedyActorPolicy, load_actors

POLICIES = (*BASELINES, PLANNER_NAME)
TABLE_KEYS = ('throughput_mbps', 'collision_rate', 'collision_penalty', 'jammer_distance_m',
              'global_reward')


def parse_args(argv):
    """Parse the command line."""
    parser = argparse.ArgumentParser(prog='uav_evaluate', description=__doc__.splitlines()[1])
    parser.add_argument('--policy', help=f'a baseline ({", ".join(BASELINES)}), the '
                        f'{PLANNER_NAME} reference, or "all" (every one of them)')
    parser.add_argument('--checkpoint', type=Path,
                        help='fly a trained policy (policy file or training checkpoint)')
    parser.add_argument('--episodes', type=int, default=20, help='episodes per policy')
    parser.add_argument('--seed', type=int, default=0, help='evaluation seed')
    add_config_arguments(parser, 'world.num_pairs=8')
    parser.add_argument('--animate', type=Path, metavar='OUT.gif',
                        help='draw the first episode of the first policy as a GIF')
    parser.add_argument('--worlds', type=int, default=32, help='episodes flown side by side')
    parser.add_argument('--json', type=Path, help='write the results here')
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error('--episodes must be >= 1')
    if args.worlds < 1:
        parser.error('--worlds must be >= 1')
    if args.seed < 0:
        parser.error('--seed must be >= 0')
    if (args.policy is None) == (args.checkpoint is None):
        parser.error('give exactly one of --policy and --checkpoint')
    if args.policy and args.policy != 'all' and args.policy not in POLICIES:
        parser.error(f'unknown policy {args.policy!r} (known: {", ".join(POLICIES)}, all)')
    return args


def format_table(results):
    """Return a plain-text table of results (one row per policy)."""
    header = ['policy'] + list(TABLE_KEYS)
    rows = []
    for result in results:
        cells = [result['policy']]
        for key in TABLE_KEYS:
            mean, ci95 = result[key]['mean'], result[key]['ci95']
            cells.append(f'{mean:.4g}' + (f' +- {ci95:.2g}' if ci95 is not None else ''))
        rows.append(cells)
    widths = [max(len(r[i]) for r in [header] + rows) for i in range(len(header))]
    lines = ['  '.join(c.ljust(w) for c, w in zip(r, widths)) for r in [header] + rows]
    lines.insert(1, '  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def resolve_policies(args):
    """Return the world config, ``[(name, policy)]`` to evaluate and the scenario names."""
    if args.checkpoint:
        actors, trained_world = load_actors(args.checkpoint)
        sections = resolve_sections(args.config, args.set, scenario=args.scenario,
                                    base=trained_layer(trained_world, args.scenario))
        world_config = sections['world']
        misfit = model_misfit(actors.num_agents, actors.obs_dim, actors.num_actions,
                              world_config)
        if misfit:
            raise ConfigError(f'{args.checkpoint}: the model does not fit this world '
                              f'({misfit})')
        trained = identify_scenario(load_world_config(overrides=trained_world))
        flown = identify_scenario(world_config)
        print(f'uav_evaluate: {args.checkpoint} was trained on scenario {trained}, '
              f'flies scenario {flown}', file=sys.stderr)
        return world_config, [('ctde', GreedyActorPolicy(actors))], {
            'trained_scenario': trained, 'flown_scenario': flown}
    sections = resolve_sections(args.config, args.set, scenario=args.scenario)
    world_config = sections['world']
    names = list(POLICIES) if args.policy == 'all' else [args.policy]
    return world_config, [(name, make_policy(name, world_config, sections['baselines'],
                                             args.seed))
                          for name in names], {'flown_scenario': identify_scenario(world_config)}


def make_policy(name, world_config, baseline_config, seed):
    """Return a baseline or the planner reference by name."""
    if name == PLANNER_NAME:
        return PlannerPolicy(world_config, baseline_config)
    return make_baseline(name, world_config, baseline_config, seed=seed)


def main(argv=None):
    """Evaluate the requested policies; print the table; write the JSON."""
    args = parse_args(argv)
    try:
        world_config, policies, scenarios = resolve_policies(args)
    except (ConfigError, ValueError) as error:
        print(f'uav_evaluate: error: {error}', file=sys.stderr)
        return 2
    results = []
    with tqdm(total=args.episodes * len(policies), desc='episodes', unit='ep',
              file=sys.stderr, disable=None) as bar:
        for name, policy in policies:
            done = [0]

            def advance(total, done=done):
                bar.update(total - done[0])
                done[0] = total
            trace = MissionTrace(world_config) if args.animate and not results else None
            _, summary = evaluate(policy, world_config, args.episodes, args.seed,
                                  num_worlds=args.worlds, progress=advance, observer=trace)
            if trace is not None:
                from uav_bringup.mission_plots import animate_mission
                print(f'wrote {animate_mission(trace.arrays(), args.animate)} ({name}, '
                      f'episode 0)', file=sys.stderr)
            results.append({'policy': name, 'episodes': args.episodes, 'seed': args.seed,
                            **scenarios,
                            **{k: summary[k] for k in METRIC_KEYS}})
    print(format_table(results))
    if args.json:
        payload = results if args.policy == 'all' else results[0]
        args.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.json.with_name(args.json.name + '.tmp')
        tmp.write_text(json.dumps(payload, indent=2) + '\n')
        tmp.replace(args.json)
    return 0


if __name__ == '__main__':
    sys.exit(main())
