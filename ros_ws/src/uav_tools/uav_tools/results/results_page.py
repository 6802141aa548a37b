"""
The results page: every trained method per scenario on held-out episodes, and the curves.

    uav_results page                # the committed runs (DEFAULT_RUNS)
    uav_results page RUN [RUN ...] --episodes 64 --seed 5000 \
        --out docs/results.md --figures docs/figures

Each RUN is a finished training run folder (``ctde``, its ablations, or a BenchMARL peer).
The runs are grouped by the scenario they were trained on and the method they trained
(``seed_results.run_label``); each group is flown on the held-out episodes of its scenario
by ``uav_results seeds`` (its JSON kept in ``--cache``/<scenario>/<method>.json, redone only
when the group's policy files or the episodes change), and every scenario's heuristics and
planner reference once beside the first group. Writes the page (``--out``): per scenario a
table of every method (mean and 95 % CI over the seeds' means, the seeds' own means, the
collision penalty and rate, the throughput over the best heuristic's and over safe_greedy's,
the wall time per run)
and the references (95 % CI over episodes); ``--figures``/results_<scenario>.png (the same
numbers as bars) and learning_curves_<scenario>.png (the greedy throughput of each method's
training-time evaluations against env steps: mean over seeds, band from the lowest to the
highest seed).
"""

import argparse
from collections import defaultdict
import csv
import hashlib
import json
import math
from pathlib import Path
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402, I100
import numpy as np  # noqa: E402
from uav_common.scenarios import identify_scenario  # noqa: E402
from uav_common.world_config import load_world_config  # noqa: E402
from uav_tools.results import seed_results  # noqa: E402
from uav_trainer.policy_file import load_actors  # noqa: E402

SCENARIO_ORDER = ('paper', 'one_pair_per_uav', 'contested', 'convoy', 'crowded', 'large')
METHOD_ORDER = ('ctde', 'ctde_teacher_fixed_pair', 'ctde_critic_none', 'mappo',
                'mappo_raw_state', 'ippo', 'qmix', 'qmix_raw_state', 'vdn', 'iql')
EVAL_KEY = 'eval/throughput_mbps'
PAPER_BASELINE = 'safe_greedy'
"""The paper's strongest heuristic: every ratio is also given to it."""
DEFAULT_RUNS = ('docs/runs/release/seed_*', 'docs/runs/ablations/critic_none_seed_*',
                'docs/runs/peers/*_seed_*', 'docs/runs/scenarios/*/seed_*',
                'docs/runs/scenarios/*/critic_none_seed_*',
                'docs/runs/scenarios/*/tuned/seed_*')
"""The committed run folders the page is drawn from (globs, from the repository root)."""
METHODS = ('Methods: `ctde` is the released recipe (`ctde_release.yaml`), `ctde_critic_none` '
           'its independent learners (`learner.critic: none`), `ctde_teacher_<heuristic>` '
           "the recipe with a scenario's own values that show the actors a heuristic "
           '(`learner.teacher`, `uav_trainer/config/scenarios/<scenario>.yaml`, the '
           "scenario's model where there is one); the others are BenchMARL's algorithms "
           '([peers.md](peers.md)).')
"""The page's key to the method names."""


def group_runs(runs):
    """Return ``{(scenario, method): [run, ...]}`` of finished run folders (sorted by name)."""
    groups = defaultdict(list)
    for run in runs:
        if not (run / 'policy.pt').is_file():
            print(f'results_page: skipping {run}: no policy.pt (not a finished run)',
                  file=sys.stderr)
            continue
        _, world = load_actors(run / 'policy.pt')
        scenario = identify_scenario(load_world_config(overrides=world))
        groups[(scenario, seed_results.run_label(run))].append(run)
    return {key: sorted(value, key=lambda r: r.name) for key, value in groups.items()}


def fingerprint(runs, episodes, seed, references):
    """Return what a group's cached evaluation depends on (its policies and episodes)."""
    digest = hashlib.sha256()
    for run in runs:
        digest.update(str(run).encode() + (run / 'policy.pt').read_bytes())
    # The references are every registered heuristic: a new one is evaluated, not missed.
    return {'policies_sha256': digest.hexdigest(), 'episodes': episodes, 'seed': seed,
            'references': list(seed_results.BASELINES) if references else False}


def evaluated(scenario, method, runs, args, references):
    """Return the group's seed_results payload, from the cache when it is current."""
    path = args.cache / scenario / f'{method}.json'
    key = fingerprint(runs, args.episodes, args.seed, references)
    if path.is_file():
        payload = json.loads(path.read_text())
        if payload.get('fingerprint') == key:
            return payload
    argv = [str(r) for r in runs] + ['--episodes', str(args.episodes), '--seed',
                                     str(args.seed), '--label', method, '--json', str(path)]
    if not references:
        argv.append('--no-references')
    print(f'results_page: evaluating {method} on {scenario} ({len(runs)} runs)',
          file=sys.stderr)
    if seed_results.main(argv) != 0:
        raise SystemExit(f'results_page: error: evaluating {method} on {scenario} failed')
    payload = json.loads(path.read_text())
    payload['fingerprint'] = key
    path.write_text(json.dumps(payload, indent=2) + '\n')
    return payload


def curve(run):
    """Return ``(env_steps, greedy throughput)`` of a run's training-time evaluations."""
    with open(run / 'metrics.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    if rows and 'key' in rows[0]:  # a peer's long format: wall_s, env_steps, key, value
        points = [(float(r['env_steps']), float(r['value'])) for r in rows
                  if r['key'] == EVAL_KEY]
    else:
        points = [(float(r['env_steps']), float(r[EVAL_KEY])) for r in rows
                  if r.get(EVAL_KEY) not in (None, '', 'nan')]
    return np.array(points).reshape(-1, 2)


def fmt(mean, ci95, digits=3):
    """Format mean ± CI (no CI: the mean alone)."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return '-'
    return f'{mean:.{digits}f}' + (f' ± {ci95:.{digits}f}' if ci95 is not None else '')


def scenario_section(scenario, payloads, references):
    """Return the markdown lines of one scenario."""
    best = references['best_heuristic'] if references else None
    bases = [best] if best else []  # the best heuristic's ratio, and the paper's baseline's
    if best and best != PAPER_BASELINE and PAPER_BASELINE in references['results']:
        bases.append(PAPER_BASELINE)
    base_thr = [references['results'][b]['throughput_mbps']['mean'] for b in bases]

    def ratios(mean):
        return ' | '.join(f'{mean / b:.2f}x' for b in base_thr) or '-'
    header = ' | '.join(f'thr / {b}' for b in bases) or 'thr / best heuristic'
    lines = [f'### `{scenario}`', '',
             '| method | seeds | throughput (Mbit/s) | per seed | collision penalty | '
             f'collision rate | {header} | wall per run (min) |',
             '|---|---:|---|---|---|---|' + '---:|' * max(len(bases), 1) + '---:|']
    for method, payload in payloads:
        summary = payload['ctde_across_seeds']
        thr = summary['throughput_mbps']
        seeds = ', '.join(f'{payload["results"][s]["throughput_mbps"]["mean"]:.3f}'
                          for s in payload['seeds'])
        if len(payload['seeds']) == 1:  # one seed: its interval over the episodes
            only = payload['results'][payload['seeds'][0]]['throughput_mbps']
            seeds = f'{fmt(**only)} (over episodes)'
        walls = [r['wall_s'] for r in payload['runs'] if r.get('wall_s')]
        wall = f'{np.mean(walls) / 60:.0f}' if walls else '-'
        lines.append(f'| **{method}** | {len(payload["seeds"])} | {fmt(thr["mean"], thr["ci95"])}'
                     f' | {seeds} | {fmt(**summary["collision_penalty"])} | '
                     f'{fmt(**summary["collision_rate"])} | {ratios(thr["mean"])} | {wall} |')
    if references:
        for name in references['references']:
            result = references['results'][name]
            label = f'{name} (reference)' if name == 'planner' else name
            lines.append(f'| {label} | - | {fmt(**result["throughput_mbps"])} | - | '
                         f'{fmt(**result["collision_penalty"])} | '
                         f'{fmt(**result["collision_rate"])} | '
                         f'{ratios(result["throughput_mbps"]["mean"])} | - |')
    return lines + ['']


def bar_figure(scenario, payloads, references, path):
    """Draw one scenario's held-out throughput as bars with their 95 % CIs."""
    names, means, errors, colors = [], [], [], []
    for method, payload in payloads:
        thr = payload['ctde_across_seeds']['throughput_mbps']
        if len(payload['seeds']) == 1:  # one seed: its interval over the episodes
            thr = payload['results'][payload['seeds'][0]]['throughput_mbps']
        count = len(payload['seeds'])
        names.append(f'{method}\n({count} seed{"s" if count > 1 else ", episodes"})')
        means.append(thr['mean'])
        errors.append(thr['ci95'] or 0.0)
        colors.append('tab:blue' if method == 'ctde' else 'tab:orange')
    for name in (references or {}).get('references', []):
        thr = references['results'][name]['throughput_mbps']
        names.append(name.replace('_', '_\n', 1) if len(name) > 10 else name)
        means.append(thr['mean'])
        errors.append(thr['ci95'] or 0.0)
        colors.append('tab:green' if name == 'planner' else 'tab:gray')
    fig, ax = plt.subplots(figsize=(max(6.0, 0.85 * len(names)), 3.6))
    ax.bar(range(len(names)), means, yerr=errors, color=colors, capsize=3)
    ax.set_xticks(range(len(names)), names, fontsize=7)
    ax.set_ylabel('held-out throughput (Mbit/s)')
    ax.set_title(f'{scenario}: methods (95 % CI over seeds; one seed: over episodes), '
                 'heuristics and planner (over episodes)', fontsize=9)
    ax.grid(axis='y', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def curve_figure(scenario, groups, references, path):
    """Draw each method's greedy training-time throughput against env steps."""
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    for index, (method, runs) in enumerate(groups):
        curves = [curve(run) for run in runs]
        curves = [c for c in curves if len(c)]
        if not curves:
            continue
        steps = curves[0][:, 0]
        common = [c for c in curves if len(c) == len(steps) and np.allclose(c[:, 0], steps)]
        values = np.stack([c[:, 1] for c in common])
        color = f'C{index}'
        ax.plot(steps, values.mean(0), color=color, label=f'{method} ({len(common)} seeds)')
        if len(common) > 1:
            ax.fill_between(steps, values.min(0), values.max(0), color=color, alpha=0.2)
    for name, style in (('planner', ':'), (references and references['best_heuristic'], '--')):
        if references and name:
            ax.axhline(references['results'][name]['throughput_mbps']['mean'], color='k',
                       linestyle=style, linewidth=1, label=f'{name} (held-out)')
    ax.set_xlabel('env steps')
    ax.set_ylabel('greedy throughput (Mbit/s)')
    ax.set_title(f'{scenario}: training-time greedy evaluations', fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def order(key, known):
    """Sort key: the known names first, in their order, then the rest by name."""
    return (known.index(key) if key in known else len(known), key)


def main(argv=None):
    """Evaluate every group (or take it from the cache); write the page and the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('runs', type=Path, nargs='*',
                        help='finished training run folders (default: DEFAULT_RUNS)')
    parser.add_argument('--episodes', type=int, default=64)
    parser.add_argument('--seed', type=int, default=5000, help='held-out evaluation seed')
    parser.add_argument('--cache', type=Path, default=Path('docs/runs/results'))
    parser.add_argument('--out', type=Path, default=Path('docs/results.md'))
    parser.add_argument('--figures', type=Path, default=Path('docs/figures'))
    args = parser.parse_args(argv)
    runs = args.runs or sorted(p for pattern in DEFAULT_RUNS for p in Path().glob(pattern)
                               if p.is_dir())
    groups = group_runs(runs)
    scenarios = sorted({s for s, _ in groups}, key=lambda s: order(s, SCENARIO_ORDER))
    args.figures.mkdir(parents=True, exist_ok=True)
    body = []
    for scenario in scenarios:
        methods = sorted({m for s, m in groups if s == scenario},
                         key=lambda m: order(m, METHOD_ORDER))
        payloads = [(m, evaluated(scenario, m, groups[(scenario, m)], args, references=i == 0))
                    for i, m in enumerate(methods)]
        references = payloads[0][1] if payloads[0][1]['references'] else None
        body += scenario_section(scenario, payloads, references)
        bars = args.figures / f'results_{scenario}.png'
        bar_figure(scenario, payloads, references, bars)
        curves = args.figures / f'learning_curves_{scenario}.png'
        curve_figure(scenario, [(m, groups[(scenario, m)]) for m in methods], references,
                     curves)
        rel = Path('figures')
        body += [f'![{scenario}: held-out throughput]({rel / bars.name})', '',
                 f'![{scenario}: learning curves]({rel / curves.name})', '']
    command = 'uav_results page' + ('' if not args.runs else ' ' + ' '.join(
        str(r) for r in args.runs))
    head = ['# Results', '',
            f'Every trained method on the held-out episodes of its scenario ({args.episodes} '
            f'episodes of seed {args.seed}, used neither in training nor in the training-time '
            'evaluations), the heuristics and the planner reference on the same episodes. A '
            "method's throughput is the mean of its seeds' means with a Student-t 95 % CI "
            "over the seeds; a reference's, the mean over the episodes with their 95 % CI. "
            'The learning curves are the greedy evaluations each trainer makes while it '
            "trains (ctde: `training.eval_episodes` of `training.eval_seed`; BenchMARL's "
            'peers: its own evaluation episodes), so their levels are not held-out numbers.',
            '', METHODS, '', 'Drawn by', '', '```bash', command, '```', '']
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text('\n'.join(head + body))
    print(f'results_page: wrote {args.out} and {2 * len(scenarios)} figures in {args.figures}',
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
