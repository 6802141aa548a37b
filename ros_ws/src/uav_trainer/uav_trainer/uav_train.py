"""
uav_train: train the CTDE actors and critic in-process over the batched world.

    uav_train --config ros_ws/src/uav_trainer/config/train.yaml --run-dir runs/ctde
    uav_train --set training.total_env_steps=20000 --set learner.batch_size=64
    uav_train --scenario contested --config ros_ws/src/uav_trainer/config/ctde_release.yaml
    uav_train --resume runs/ctde/checkpoints/latest.pt --set training.total_env_steps=2e6
    uav_train --from-bag runs/mission/bag [runs/other/bag ...] --run-dir runs/offline
    uav_train --algorithm mappo --scenario paper --set training.seed=0 --run-dir runs/mappo
    uav_train --resume runs/mappo            # an interrupted run, from its last checkpoint

The run folder gets the resolved config (config.yaml), metrics.csv and TensorBoard events
with namespaced keys, the baselines' evaluation on the same episodes (baselines.json),
checkpoints, and at the end the actors alone (policy.pt) and summary.json. With
``--from-bag`` the transitions come from recorded bags instead of the world
(``uav_trainer.bag_training``): the bags are checked whole before anything is written, the
budget is what they hold, and the config is the recording run's (``BAG/../config.yaml``,
every section) unless ``--config`` files are given. ``--algorithm`` trains one of
BenchMARL's algorithms on the same world and budget instead (``uav_trainer.peers``: MAPPO,
IPPO, QMIX, VDN, IQL); ``ctde``, the paper's method, is the default. ``--resume`` takes a
checkpoint or a run folder (its last checkpoint: ``checkpoints/latest.pt``, or for a
BenchMARL run the newest whole one it keeps) and goes on in that folder with its own config.

The start-up line names the world's kernel (``world.kernel``: numpy, the reference, by
default; ctde_release.yaml takes 'auto', the compiled one where numba is installed;
``$UAV_WORLD_KERNEL`` overrides both), torch's threads (``training.torch_threads``) and the
device. A device or thread count that cannot be had is one line, before anything is written.
"""

import argparse
import datetime
import json
import os
from pathlib import Path
import sys

import torch
from tqdm import tqdm
from uav_agent.baselines import BASELINES, make_baseline
from uav_common.bags import BagError
from uav_common.params import ConfigError, dump_params
from uav_common.registry import add_config_arguments, resolve_sections
from uav_relay_sim.episode_metrics import METRIC_KEYS
from uav_relay_sim.evaluation import evaluate
from uav_trainer.bag_training import bag_transitions, check_bags, TransitionTrainer
from uav_trainer.learning import resolve_device
from uav_trainer.peers import ALGORITHMS
from uav_trainer.training import set_torch_threads, Trainer


def evaluate_baselines(sections, path):
    """Fly every baseline on the training run's evaluation episodes; write JSON."""
    training = sections['training']
    results = []
    for name in BASELINES:
        policy = make_baseline(name, sections['world'], sections['baselines'],
                               seed=training.eval_seed)
        _, summary = evaluate(policy, sections['world'], training.eval_episodes,
                              training.eval_seed, num_worlds=min(training.eval_episodes, 64))
        results.append({'policy': name, 'episodes': training.eval_episodes,
                        'seed': training.eval_seed, **summary})
    path.write_text(json.dumps(results, indent=2) + '\n')
    return results


def startup_line(kernel, sections, device):
    """Return what runs: the world's kernel and where it came from, threads, device."""
    source = ('$UAV_WORLD_KERNEL' if 'UAV_WORLD_KERNEL' in os.environ
              else f"world.kernel={sections['world'].kernel}")
    return (f'world kernel {kernel} ({source}), torch threads {torch.get_num_threads()}, '
            f'device {device}')


def parse_args(argv):
    """Parse the command line."""
    parser = argparse.ArgumentParser(
        prog='uav_train', description=__doc__.splitlines()[1],
        epilog='The world kernel: world.kernel (numpy, the reference, by default and in '
               'ctde_release.yaml; auto: the compiled numba step where installed); '
               '$UAV_WORLD_KERNEL, when set, overrides it '
               f'(here: {os.environ.get("UAV_WORLD_KERNEL", "unset")}). The start-up line '
               'says which kernel runs.')
    add_config_arguments(parser, 'training.total_env_steps=20000')
    parser.add_argument('--run-dir', type=Path, help='run folder (default: runs/<time>-train)')
    parser.add_argument('--resume', type=Path, metavar='CHECKPOINT_OR_RUN',
                        help='continue from this checkpoint or run folder')
    parser.add_argument('--from-bag', type=Path, nargs='+', metavar='BAG',
                        help='train offline from the transitions of recorded bags')
    parser.add_argument('--algorithm', metavar='NAME',
                        help=f"ctde (the paper's, default) or BenchMARL's "
                             f'{", ".join(ALGORITHMS)} (uav_trainer.peers)')
    parser.add_argument('--peer-set', action='append', default=[], metavar='PART.KEY=VALUE',
                        help='one BenchMARL value for --algorithm, e.g. experiment.lr=1e-4, '
                             'algorithm.entropy_coef=0.01, task.reward=individual')
    parser.add_argument('--device', choices=('auto', 'cpu', 'cuda'),
                        help="the learner's device (training.device; after --set)")
    args = parser.parse_args(argv)
    if args.algorithm not in (None, 'ctde', *ALGORITHMS):
        parser.error(f'unknown --algorithm {args.algorithm!r} (known: ctde, '
                     f'{", ".join(ALGORITHMS)})')
    if args.algorithm not in (None, 'ctde') and args.from_bag:
        parser.error('--algorithm trains in-process: no --from-bag')
    if args.resume:
        try:
            args.run_dir, args.resume, run_algorithm = resume_source(args.resume, args.run_dir)
        except ConfigError as error:
            parser.error(str(error))
        if args.algorithm not in (None, run_algorithm):
            parser.error(f'--resume: {args.run_dir} is a {run_algorithm} run, not '
                         f'--algorithm {args.algorithm}')
        args.algorithm = run_algorithm
        if args.algorithm != 'ctde' and (args.config or args.peer_set or any(
                not item.startswith('training.total_env_steps=') for item in args.set)):
            parser.error(f'--resume of a {args.algorithm} run keeps every value of its own '
                         "(BenchMARL's config.pkl): only --set training.total_env_steps")
    args.algorithm = args.algorithm or 'ctde'
    if args.peer_set and args.algorithm == 'ctde':
        parser.error('--peer-set is for a BenchMARL --algorithm')
    if args.resume and args.from_bag:
        parser.error('--resume and --from-bag cannot be combined')
    if args.scenario and args.resume:
        parser.error('--scenario and --resume cannot be combined (the run keeps its world)')
    return args


def resume_source(path, run_dir=None):
    """
    Return ``(run folder, checkpoint, algorithm)`` of a ``--resume`` checkpoint or run folder.

    Our runs keep ``RUN/checkpoints/latest.pt``; a BenchMARL run (``RUN/benchmarl.json``) keeps
    ``RUN/<experiment>/checkpoints/checkpoint_<env steps>.pt``, its newest whole one taken.

    :raises ConfigError: naming the path where there is no checkpoint to go on from.
    """
    from uav_trainer.peers import latest_checkpoint
    path = path.resolve()
    if path.is_dir():
        folder = path
    elif len(path.parents) > 2 and (path.parents[2] / 'benchmarl.json').exists():
        folder = path.parents[2]
    else:
        folder = path.parent.parent
    if run_dir is not None and run_dir.resolve() != folder:
        raise ConfigError(f'--resume {path} goes on in its own run folder {folder}, not '
                          f'--run-dir {run_dir}')
    if (folder / 'benchmarl.json').exists():
        algorithm = json.loads((folder / 'benchmarl.json').read_text())['algorithm']
        checkpoint = path if path.is_file() else latest_checkpoint(folder)
        if checkpoint is None:
            raise ConfigError(f'--resume {path}: the {algorithm} run has no whole checkpoint '
                              'yet (one every tenth of the budget): start it again')
    else:
        algorithm = 'ctde'
        checkpoint = path if path.is_file() else folder / 'checkpoints' / 'latest.pt'
    if not checkpoint.is_file():
        raise ConfigError(f'--resume {path}: no checkpoint {checkpoint}')
    return folder, checkpoint, algorithm


def main(argv=None):
    """Train; print the run folder at the end."""
    args = parse_args(argv)
    if args.device:
        args.set = [*args.set, f'training.device={args.device}']
    try:
        run_dir, sections = resolve_run(args)
        device = resolve_device(sections['training'].device)  # before anything is written
        set_torch_threads(sections['training'].torch_threads)
    except (ConfigError, BagError, ValueError) as error:
        print(f'uav_train: error: {error}', file=sys.stderr)
        return 2
    if not args.resume and (run_dir / 'metrics.csv').exists():
        print(f'uav_train: error: {run_dir} already holds a run (go on with: uav_train '
              f'--resume {run_dir})',
              file=sys.stderr)
        return 2
    run_dir.mkdir(parents=True, exist_ok=True)
    bar, progress = progress_bar(sections['training'].total_env_steps)
    if args.algorithm != 'ctde':
        return train_peer_run(args, sections, run_dir, progress, bar)
    return train_ctde(args, sections, run_dir, progress, bar, device)


def resolve_run(args):
    """
    Return ``(run folder, sections)`` of the run the arguments ask for.

    A resumed run reads its own ``config.yaml`` first; one from bags the recording's (when
    no ``--config`` is given) and takes its budget from the bags, every one checked.

    :raises ConfigError, BagError: naming what is wrong.
    """
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    if args.resume:
        run_dir = args.run_dir  # the checkpoint's own folder (resume_source)
        config_paths = [run_dir / 'config.yaml', *args.config]
    elif args.from_bag:
        run_dir = args.run_dir or Path('runs') / f'{stamp}-offline'
        recorded = args.from_bag[0].resolve().parent / 'config.yaml'
        config_paths = ([recorded] if recorded.exists() and not args.config
                        else []) + args.config
    else:
        run_dir = args.run_dir or Path('runs') / f'{stamp}-train'
        config_paths = args.config
    sections = resolve_sections(config_paths, args.set, scenario=args.scenario)
    if args.from_bag and sections['learner'].teacher != 'none':
        raise ConfigError(f"learner.teacher is {sections['learner'].teacher!r}, but bags "
                          'carry no teacher labels (only in-process training makes '
                          'them): set learner.teacher=none for --from-bag')
    if args.from_bag:  # every bag checked, and the budget it holds, before any output
        total = check_bags(args.from_bag, sections['world'])
        sections = resolve_sections(config_paths,
                                    args.set + [f'training.total_env_steps={total}'],
                                    scenario=args.scenario)
    return run_dir, sections


def progress_bar(total):
    """Return ``(bar, progress)``: a tqdm bar (off when not a terminal) and its callback."""
    bar = tqdm(total=total, unit='step', unit_scale=True, desc='uav_train', file=sys.stderr,
               dynamic_ncols=True, mininterval=1.0, disable=None)  # off when not a terminal

    def progress(env_steps, total_steps, status):
        bar.update(env_steps - bar.n)
        bar.set_postfix_str(status)
        if not sys.stderr.isatty():
            print(f'uav_train: {env_steps}/{total_steps} steps: {status}', file=sys.stderr)
    return bar, progress


def train_ctde(args, sections, run_dir, progress, bar, device):
    """Train our CTDE learner (in-process or from bags), write summary.json; 2 on bad input."""
    if args.from_bag:
        print("uav_train: the bags' transitions are used without checking their mission tags "
              '(no key needed: offline data is trusted by whoever holds the files)',
              file=sys.stderr)
        trainer = TransitionTrainer(sections, run_dir,
                                    bag_transitions(args.from_bag, sections['world']),
                                    progress=progress)
    else:
        trainer = Trainer(sections, run_dir, progress=progress)
        print(f'uav_train: {startup_line(trainer.world.kernel, sections, device)}',
              file=sys.stderr)
    try:
        if args.resume:
            trainer.load_checkpoint(args.resume)
            bar.update(trainer.env_steps)
        else:
            dump_params(sections, run_dir / 'config.yaml',
                        header='Resolved config of this training run (uav_train).')
            evaluate_baselines(sections, run_dir / 'baselines.json')
        trainer.run()
    except ValueError as error:
        print(f'uav_train: error: {error}', file=sys.stderr)
        return 2
    finally:
        bar.close()
    summary = trainer.evaluate_greedy()
    (run_dir / 'summary.json').write_text(json.dumps(
        {'policy': 'ctde', 'episodes': sections['training'].eval_episodes,
         'seed': sections['training'].eval_seed, 'env_steps': trainer.env_steps,
         'skipped_batches': trainer.learner.skipped_batches,
         **{k: summary[k] for k in METRIC_KEYS}}, indent=2) + '\n')
    print(f'run folder: {run_dir}')
    return 0


def train_peer_run(args, sections, run_dir, progress, bar):
    """Train BenchMARL's ``args.algorithm`` (``uav_trainer.peers``); 2 on bad input."""
    from uav_trainer.peers import resume_peer, train_peer
    try:
        if args.resume:
            resume_peer(sections, run_dir, args.resume, progress)
        else:
            dump_params(sections, run_dir / 'config.yaml',
                        header=f'Resolved config of this training run (uav_train --algorithm '
                               f'{args.algorithm}).')
            train_peer(args.algorithm, sections, run_dir, progress, args.peer_set,
                       args.scenario)
    except ConfigError as error:
        print(f'uav_train: error: {error}', file=sys.stderr)
        return 2
    finally:
        bar.close()
    print(f'run folder: {run_dir}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
