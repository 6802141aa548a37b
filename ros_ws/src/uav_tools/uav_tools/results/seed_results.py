"""
Results over training seeds, on held-out episodes: every trained policy, heuristic, planner.

    uav_results seeds RUN [RUN ...] --episodes 64 --seed 5000 \
        --json docs/runs/heldout.json --markdown docs/runs/heldout.md

Each RUN is a finished ``uav_train`` folder, of ``ctde`` or of a BenchMARL peer (its
``policy.pt`` is flown greedily in the world it was trained in, or in ``--scenario NAME``
laid over it). ``--label`` names the method (by default the run's algorithm: ``ctde``,
``ctde_critic_none`` for ``learner.critic: none``, or the peer's name);
``--no-references`` leaves out the heuristics and the planner.

Every policy flies the same ``--episodes`` episodes of ``--seed``:
pick a seed used neither in training (``training.seed``) nor in the training-time
evaluations (``training.eval_seed``), so nothing was tuned on them. Reports, per metric,
the mean and 95 % CI over the episodes for each seed, and across seeds the mean of the
seed means with a Student-t 95 % CI over the seeds; every heuristic and the planner
reference on the same episodes; and each policy's throughput over the best heuristic's
(random, a lower bound, is never the best).
"""

import argparse
import csv
import json
import math
from pathlib import Path
import sys

import numpy as np
from tqdm import tqdm
from uav_agent.baselines import BASELINES, make_baseline
from uav_agent.planner import PLANNER_NAME, PlannerPolicy
from uav_common.baseline_config import BaselineConfig
from uav_common.registry import resolve_sections
from uav_common.scenarios import identify_scenario, model_misfit, trained_layer
from uav_common.world_config import load_world_config
from uav_relay_sim.evaluation import evaluate
from uav_trainer.policy_file import GreedyActorPolicy, load_actors
import yaml

KEYS = ('throughput_mbps', 'collision_rate', 'collision_penalty', 'jammer_distance_m',
        'global_reward')
# Student-t 97.5 % quantiles by degrees of freedom (scipy is not a dependency).
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
        9: 2.262, 10: 2.228}


def across(means):
    """Return the mean of per-seed means and the half-width of its t 95 % CI."""
    means = np.asarray(means, dtype=float)
    if len(means) < 2:
        return float(means.mean()), None
    half = T975.get(len(means) - 1, 1.96) * means.std(ddof=1) / math.sqrt(len(means))
    return float(means.mean()), float(half)


def cell(mean, ci95):
    """Format mean +- CI."""
    return f'{mean:.3f}' + (f' ± {ci95:.3f}' if ci95 is not None else '')


STATE_USERS = ('mappo', 'qmix')
"""BenchMARL's algorithms that read the global state s (MAPPO's critic, QMIX's mixer)."""


def run_label(run):
    """
    Return the method a run folder trained: a peer's algorithm, ctde or its ablation.

    A MAPPO or QMIX run made before the global state was normalized for BenchMARL is
    ``<algorithm>_raw_state``: another input, so another method; a peer trained on each
    UAV's r_i (``task.reward=individual``) is ``<algorithm>_individual_reward``; a ctde run
    with demonstrations (``learner.teacher``) is ``ctde_teacher_<heuristic>``.
    """
    peer = run / 'benchmarl.json'
    if peer.is_file():
        used = json.loads(peer.read_text())
        # Before the state was normalized, the mixer and the critic got the raw s.
        raw = used['algorithm'] in STATE_USERS and 'task.state' not in used.get('changes', {})
        reward = used.get('task', {}).get('reward', 'global')
        return (used['algorithm'] + ('_raw_state' if raw else '')
                + ('' if reward == 'global' else f'_{reward}_reward'))
    document = yaml.safe_load((run / 'config.yaml').read_text()) or {}
    learner = document.get('/**', {}).get('ros__parameters', {}).get('learner', {})
    label = 'ctde' if learner.get('critic', 'v') == 'v' else f'ctde_critic_{learner["critic"]}'
    teacher = learner.get('teacher', 'none')
    return label if teacher == 'none' else f'{label}_teacher_{teacher}'


def run_wall_s(run):
    """Return a run's training wall time in seconds (its metrics.csv's last row)."""
    with open(run / 'metrics.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    return float(rows[-1]['wall_s']) if rows else None


def load_runs(runs, scenario=None):
    """
    Return ``[(run, actors, world_config)]`` and the trained scenario of finished runs.

    :raises ValueError: naming the run that is unfinished, of another world than the first,
        or whose model does not fit the ``scenario`` it is to fly.
    """
    trained = []
    for run in runs:
        policy = run / 'policy.pt'
        if not policy.is_file():
            raise ValueError(f'{policy} is missing (is {run} a finished run?)')
        actors, world = load_actors(policy)
        config = resolve_sections([], scenario=scenario,
                                  base=trained_layer(world, scenario))['world']
        misfit = model_misfit(actors.num_agents, actors.obs_dim, actors.num_actions, config)
        if misfit:
            raise ValueError(f'{policy}: the model does not fit scenario {scenario} ({misfit})')
        trained.append((run, actors, config, identify_scenario(load_world_config(
            overrides=world))))
    first = trained[0]
    for run, _, config, _ in trained[1:]:
        if config != first[2]:
            raise ValueError(f'{run} was trained in another world than {first[0]}')
    return [t[:3] for t in trained], first[3]


def evaluate_policies(policies, world_config, episodes, seed, worlds):
    """Return ``{name: {metric: {mean, ci95}}}`` of ``[(name, policy)]`` on the same episodes."""
    results = {}
    for name, policy in tqdm(policies, desc='policies', file=sys.stderr, disable=None):
        _, summary = evaluate(policy, world_config, episodes, seed, num_worlds=worlds)
        results[name] = {k: summary[k] for k in KEYS}
    return results


def reference_policies(world_config, seed):
    """Return ``[(name, policy)]`` of every heuristic and the planner reference."""
    policies = [(name, make_baseline(name, world_config, seed=seed)) for name in BASELINES]
    policies.append((PLANNER_NAME, PlannerPolicy(world_config, BaselineConfig())))
    return policies


def main(argv=None):
    """Evaluate; print and write the tables."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('runs', type=Path, nargs='+', help='finished uav_train run folders')
    parser.add_argument('--episodes', type=int, default=64)
    parser.add_argument('--seed', type=int, default=5000, help='held-out evaluation seed')
    parser.add_argument('--worlds', type=int, default=64, help='episodes flown side by side')
    parser.add_argument('--label', help='the method (default: the algorithm of the runs)')
    parser.add_argument('--scenario', help='fly this scenario (default: the trained world)')
    parser.add_argument('--no-references', dest='references', action='store_false',
                        help='leave out the heuristics and the planner reference')
    parser.add_argument('--json', type=Path)
    parser.add_argument('--markdown', type=Path)
    args = parser.parse_args(argv)
    try:
        trained, trained_scenario = load_runs(args.runs, args.scenario)
        labels = {run_label(run) for run in args.runs}
    except (ValueError, KeyError) as error:
        print(f'seed_results: error: {error}', file=sys.stderr)
        return 2
    if args.label is None and len(labels) > 1:
        print(f'seed_results: error: the runs trained different methods '
              f'({", ".join(sorted(labels))}): give --label or evaluate them apart',
              file=sys.stderr)
        return 2
    label = args.label or labels.pop()
    world_config = trained[0][2]
    seeds = [f'{label} ({run.name})' for run, _, _ in trained]
    policies = [(name, GreedyActorPolicy(actors))
                for name, (_, actors, _) in zip(seeds, trained)]
    references = reference_policies(world_config, args.seed) if args.references else []
    results = evaluate_policies(policies + references, world_config, args.episodes, args.seed,
                                args.worlds)
    payload = summarize(results, seeds, [name for name, _ in references], args)
    payload.update({'label': label, 'trained_scenario': trained_scenario,
                    'scenario': identify_scenario(world_config),
                    'runs': [{'name': name, 'path': str(run), 'wall_s': run_wall_s(run)}
                             for name, (run, _, _) in zip(seeds, trained)]})
    text = markdown(payload)
    print(text, end='')
    for path, content in ((args.json, json.dumps(payload, indent=2) + '\n'),
                          (args.markdown, text)):
        if path:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(content)
    return 0


def summarize(results, seeds, references, args):
    """Return the JSON payload: every result, the across-seed summary, the ratios."""
    heuristics = [n for n in references if n not in ('random', PLANNER_NAME)]
    best = max(heuristics, key=lambda n: results[n]['throughput_mbps']['mean'], default=None)
    combined = {k: across([results[s][k]['mean'] for s in seeds]) for k in KEYS}
    payload = {'episodes': args.episodes, 'seed': args.seed, 'best_heuristic': best,
               'results': results, 'seeds': seeds, 'references': references,
               'ctde_across_seeds': {k: {'mean': m, 'ci95': c} for k, (m, c) in
                                     combined.items()}}
    if best is not None:
        payload['throughput_ratio_to_best_heuristic'] = {
            s: results[s]['throughput_mbps']['mean'] / results[best]['throughput_mbps']['mean']
            for s in seeds}
    return payload


def markdown(payload):
    """Return the payload as a markdown table."""
    results, seeds, best = payload['results'], payload['seeds'], payload['best_heuristic']
    combined = {k: (v['mean'], v['ci95']) for k, v in payload['ctde_across_seeds'].items()}
    lines = [f'Held-out: {payload["episodes"]} episodes of seed {payload["seed"]} on '
             f'`{payload["scenario"]}`; ± is the 95 % CI over episodes (over seeds for the '
             'across-seeds row).', '',
             '| policy | ' + ' | '.join(KEYS) + (f' | thr / {best} |' if best else ' |'),
             '|---' * (len(KEYS) + 1 + bool(best)) + '|']

    def ratio(mean):
        return f' {mean / results[best]["throughput_mbps"]["mean"]:.2f}x |' if best else ''

    def cells(name):
        return ' | '.join(cell(results[name][k]['mean'], results[name][k]['ci95'])
                          for k in KEYS)
    for name in seeds:
        lines.append(f'| {name} | {cells(name)} |'
                     + ratio(results[name]['throughput_mbps']['mean']))
    count = f'{len(seeds)} seed' + 's' * (len(seeds) != 1)
    lines.append(f'| **{payload["label"]}, {count}** | ' + ' | '.join(
        cell(*combined[k]) for k in KEYS) + ' |' + ratio(combined['throughput_mbps'][0]))
    for name in payload['references']:
        label = f'{name} (reference)' if name == PLANNER_NAME else name
        lines.append(f'| {label} | {cells(name)} |'
                     + ratio(results[name]['throughput_mbps']['mean']))
    return '\n'.join(lines) + '\n'


if __name__ == '__main__':
    sys.exit(main())
