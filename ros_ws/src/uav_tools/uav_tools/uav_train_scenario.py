"""
The recipe for a scenario: train it at several seeds, choose its model, evaluate held out.

    uav_train_scenario --scenario contested                  # 3 seeds, 2 at once
    uav_train_scenario --scenario my_world --config my_world.yaml --release
    uav_train_scenario --scenario crowded --seeds 0 1 2 --set learner.n_step=3
    uav_train_scenario --scenario paper --algorithm qmix     # a peer's 3 seeds, held out

1. Trains ``ctde`` with the released recipe (``world.yaml``, ``train.yaml``,
   ``ctde_release.yaml``, then ``uav_trainer/config/scenarios/<NAME>.yaml`` where a scenario
   has tuned values of its own, then ``--config`` files and ``--set`` values) at each of
   ``--seeds``, ``--parallel`` runs at a time on one torch thread each, into
   ``--out``/seed_<S> (default ``runs/scenarios/<NAME>``). A finished seed (its
   ``policy.pt``) is kept; an interrupted one resumes from its ``checkpoints/latest.pt``.
2. Chooses the model by a rule fixed before any held-out episode is flown: the seed whose
   final greedy policy makes the highest throughput on the training-time evaluation
   episodes (``summary.json``: ``training.eval_episodes`` of ``training.eval_seed``).
   ``choice.json`` records every seed's value and the choice.
3. Flies every seed, the heuristics and the planner on the held-out episodes
   (``--episodes`` of ``--heldout-seed``, 64 of 5000) with ``uav_results seeds``:
   ``heldout.json`` and ``heldout.md``.
4. With ``--release``, copies the chosen ``policy.pt`` to ``models/<NAME>.pt`` and its
   resolved config to ``models/<NAME>.yaml``.

With ``--algorithm`` one of BenchMARL's algorithms (``uav_trainer.peers``) trains instead,
on the recipe without the scenario's tuned values (those tune ``ctde``'s learner) and with
``--peer-set`` values, into ``--out``/seed_<S> (default ``runs/scenarios/<NAME>/<ALGORITHM>``);
an interrupted seed resumes from its newest whole BenchMARL checkpoint (one without any is
moved aside to ``seed_<S>.interrupted`` and trained again). Steps 1-3 are the same; there is
no ``--release`` for a peer (``models/`` holds the released ``ctde`` policies).

Every minute it prints one line: each seed's env steps so far (from its metrics.csv).
"""

import argparse
import csv
import json
from pathlib import Path
import shutil
import subprocess
import sys
import time

from uav_common.params import ConfigError
from uav_common.scenarios import scenario_names
from uav_tools.harness import REPO
from uav_tools.results import seed_results
from uav_trainer.peers import ALGORITHMS, latest_checkpoint

ROOT = REPO
RECIPE = [ROOT / 'ros_ws/src/uav_relay_sim/config/world.yaml',
          ROOT / 'ros_ws/src/uav_trainer/config/train.yaml',
          ROOT / 'ros_ws/src/uav_trainer/config/ctde_release.yaml']
"""The released recipe, in order; a scenario's own overlay goes over it."""
TUNED = ROOT / 'ros_ws/src/uav_trainer/config/scenarios'
"""Where a scenario's tuned training values live (``<NAME>.yaml``), if it has any."""


def recipe(scenario, configs):
    """Return the --config files of a scenario's training, in order."""
    tuned = TUNED / f'{scenario}.yaml'
    return [*RECIPE, *([tuned] if tuned.is_file() else []), *configs]


def command(scenario, configs, sets, seed, run_dir, algorithm='ctde', peer_sets=()):
    """
    Return the uav_train command of one seed (a resume where it was interrupted).

    A peer's seed that stopped before its first whole checkpoint is moved aside to
    ``seed_<S>.interrupted`` (replacing an older one) and starts again.
    """
    if algorithm == 'ctde':
        latest = run_dir / 'checkpoints' / 'latest.pt'
        if latest.is_file():
            return ['uav_train', '--resume', str(latest)]
    elif latest_checkpoint(run_dir) is not None:
        return ['uav_train', '--resume', str(run_dir)]
    elif (run_dir / 'metrics.csv').exists():
        aside = run_dir.with_name(f'{run_dir.name}.interrupted')
        shutil.rmtree(aside, ignore_errors=True)
        run_dir.rename(aside)
        print(f'train_scenario: seed {seed} stopped before its first checkpoint: moved to '
              f'{aside}, starting again', flush=True)
        run_dir.mkdir(parents=True)
    argv = ['uav_train', '--scenario', scenario]
    if algorithm != 'ctde':
        argv += ['--algorithm', algorithm]
    for path in (recipe(scenario, configs) if algorithm == 'ctde' else [*RECIPE, *configs]):
        argv += ['--config', str(path)]
    for item in [*sets, f'training.seed={seed}', 'training.torch_threads=1']:
        argv += ['--set', item]
    for item in peer_sets:
        argv += ['--peer-set', item]
    return argv + ['--run-dir', str(run_dir)]


def env_steps(run_dir):
    """Return the env steps a run has logged (0 before its first row)."""
    try:
        with open(run_dir / 'metrics.csv', newline='') as f:
            rows = list(csv.DictReader(f))
        return int(float(rows[-1]['env_steps'])) if rows else 0
    except (OSError, KeyError, ValueError):
        return 0


def train(args, seeds):
    """Run every unfinished seed, ``--parallel`` at a time; return the failed ones."""
    pending = [s for s in seeds if not (args.out / f'seed_{s}' / 'policy.pt').is_file()]
    running, failed, last = {}, [], 0.0
    while pending or running:
        while pending and len(running) < args.parallel:
            seed = pending.pop(0)
            run_dir = args.out / f'seed_{seed}'
            run_dir.mkdir(parents=True, exist_ok=True)
            argv = command(args.scenario, args.config, args.set, seed, run_dir,
                           args.algorithm, args.peer_set)
            log = open(run_dir / 'train.log', 'a')
            print(f'train_scenario: seed {seed}: {" ".join(argv)}', flush=True)
            running[seed] = (subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT), log)
        for seed, (process, log) in list(running.items()):
            if process.poll() is not None:
                log.close()
                del running[seed]
                if process.returncode != 0:
                    failed.append(seed)
                    print(f'train_scenario: seed {seed} failed (exit {process.returncode}); '
                          f'see {args.out / f"seed_{seed}" / "train.log"}', flush=True)
        if time.monotonic() - last > 60 and running:
            last = time.monotonic()
            print('train_scenario: ' + ', '.join(
                f'seed {s} {env_steps(args.out / f"seed_{s}")} steps' for s in running),
                flush=True)
        time.sleep(1)
    return failed


def choose(args, seeds):
    """Apply the rule: the highest training-time greedy throughput; write choice.json."""
    values = {}
    for seed in seeds:
        summary = json.loads((args.out / f'seed_{seed}' / 'summary.json').read_text())
        values[seed] = summary['throughput_mbps']['mean']
    chosen = max(values, key=values.get)
    (args.out / 'choice.json').write_text(json.dumps({
        'rule': 'highest final greedy throughput on the training-time evaluation episodes '
                '(summary.json), fixed before any held-out episode is flown',
        'training_time_throughput_mbps': {str(s): v for s, v in values.items()},
        'chosen_seed': chosen}, indent=2) + '\n')
    return chosen


def main(argv=None):
    """Train, choose, evaluate and (with --release) publish a scenario's model."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--scenario', required=True, help='a named scenario')
    parser.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2])
    parser.add_argument('--parallel', type=int, default=2, help='runs at once')
    parser.add_argument('--config', type=Path, action='append', default=[],
                        help='more parameter files over the recipe (repeatable)')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE')
    parser.add_argument('--algorithm', default='ctde',
                        help=f"ctde (default) or BenchMARL's {', '.join(ALGORITHMS)}")
    parser.add_argument('--peer-set', action='append', default=[], metavar='PART.KEY=VALUE',
                        help='one BenchMARL value for a peer --algorithm (repeatable)')
    parser.add_argument('--out', type=Path,
                        help='default: runs/scenarios/<NAME>, for a peer .../<ALGORITHM>')
    parser.add_argument('--episodes', type=int, default=64, help='held-out episodes')
    parser.add_argument('--heldout-seed', type=int, default=5000)
    parser.add_argument('--release', action='store_true',
                        help='copy the chosen model to MODELS/<NAME>.pt')
    parser.add_argument('--models', type=Path, default=ROOT / 'models', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    try:
        names = scenario_names()
    except ConfigError as error:
        parser.error(str(error))
    if args.scenario not in names:
        parser.error(f'unknown scenario {args.scenario!r} (known: {", ".join(names)})')
    if args.parallel < 1:
        parser.error('--parallel must be >= 1')
    if args.algorithm not in ('ctde', *ALGORITHMS):
        parser.error(f'unknown --algorithm {args.algorithm!r} (known: ctde, '
                     f'{", ".join(ALGORITHMS)})')
    if args.algorithm == 'ctde' and args.peer_set:
        parser.error('--peer-set is for a BenchMARL --algorithm')
    if args.algorithm != 'ctde' and args.release:
        parser.error(f'--release publishes ctde models; {args.algorithm} runs stay in --out')
    if args.out is None:
        args.out = Path('runs') / 'scenarios' / args.scenario
        args.out = args.out if args.algorithm == 'ctde' else args.out / args.algorithm
    failed = train(args, args.seeds)
    if failed:
        print(f'train_scenario: error: seeds {failed} did not finish; nothing chosen',
              file=sys.stderr)
        return 1
    chosen = choose(args, args.seeds)
    print(f'train_scenario: chose seed {chosen} (rule in {args.out / "choice.json"})',
          flush=True)
    runs = [str(args.out / f'seed_{s}') for s in args.seeds]
    if seed_results.main([*runs, '--episodes', str(args.episodes), '--seed',
                          str(args.heldout_seed), '--json', str(args.out / 'heldout.json'),
                          '--markdown', str(args.out / 'heldout.md')]) != 0:
        return 1
    if args.release:
        models = args.models
        shutil.copy(args.out / f'seed_{chosen}' / 'policy.pt', models / f'{args.scenario}.pt')
        shutil.copy(args.out / f'seed_{chosen}' / 'config.yaml',
                    models / f'{args.scenario}.yaml')
        print(f'train_scenario: wrote {models / args.scenario}.pt and .yaml', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
