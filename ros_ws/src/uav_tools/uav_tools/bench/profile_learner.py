"""
Profile in-process training (``uav_train``'s loop): where one run's time goes, by part.

    uav_bench profile --steps 8000 --json docs/runs/bench/learner/profile.json

Runs ``Trainer.run`` of the released configuration (world.yaml, train.yaml,
ctde_release.yaml; ``--set`` overrides) for ``learning_starts + --steps`` env steps, with
timers around each part of the loop (a wrapped method's own time, its timed callees'
taken out): the world's step (less its observation building where the numpy world does
that apart), the observations (``NumpyBackend.observe``), acting, replay insert, sampling,
the reward weighting, the update's forward (what ``CTDELearner.update`` does outside its
timed callees: forward, targets, losses), backward, gradient clipping, the finiteness
check, optimizer steps, target updates, priority write-back, statistics, logging
(metrics.csv, TensorBoard), evaluation episodes and checkpoints. Each part's time per call
(CPU time of the process and wall time) is scaled to the counts of the released run
(1.2e6 env steps, B = 16: 75,000 iterations, 74,375 updates, 25 evaluations, 240 log rows,
4 checkpoints), so the table says what each part costs a whole run.
"""

import argparse
import dataclasses
import functools
import os
from pathlib import Path
import sys
import tempfile
import time

import torch
from uav_common.registry import resolve_sections
from uav_tools.harness import cpu_model, REPO, write_json
from uav_trainer import learning
from uav_trainer.training import Trainer

RELEASE = ('ros_ws/src/uav_relay_sim/config/world.yaml',
           'ros_ws/src/uav_trainer/config/train.yaml',
           'ros_ws/src/uav_trainer/config/ctde_release.yaml')


class Timers:
    """Exclusive CPU and wall time per part: a timed call's timed callees are taken out."""

    def __init__(self):
        """Start with no parts."""
        self.parts = {}
        self.stack = []

    def wrap(self, part, function):
        """Return ``function`` timed as ``part``."""
        @functools.wraps(function)
        def timed(*args, **kwargs):
            frame = [0.0, 0.0]  # the timed callees' cpu, wall
            self.stack.append(frame)
            cpu, wall = time.process_time(), time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
                self.stack.pop()
                entry = self.parts.setdefault(part, {'calls': 0, 'cpu_s': 0.0, 'wall_s': 0.0})
                entry['calls'] += 1
                entry['cpu_s'] += cpu - frame[0]
                entry['wall_s'] += wall - frame[1]
                if self.stack:
                    self.stack[-1][0] += cpu
                    self.stack[-1][1] += wall
        return timed

    def patch(self, owner, name, part):
        """Replace ``owner.name`` by its timed version (where the revision has it)."""
        if hasattr(owner, name):
            setattr(owner, name, self.wrap(part, getattr(owner, name)))

    def reset(self):
        """Forget what was timed so far."""
        self.parts = {}


def instrument(timers, trainer):
    """Wrap the parts of ``trainer``'s loop in timers (methods of its own objects)."""
    core, learner, replay, world = trainer.core, trainer.learner, trainer.replay, trainer.world
    nn_utils = torch.nn.utils
    optimizers = (learner.actor_optimizer, learner.critic_optimizer)
    parts = {  # part: (owner, its methods timed as that part), ...
        'world step': ((world, 'step', 'reset_worlds'),),
        'observation building': ((world.backend, 'observe'),) if world.kernel == 'numpy' else (),
        'acting (actors forward, epsilon-greedy)': ((learner, 'act'),),
        'replay insert': ((replay, 'add'), (learner, 'observe'), (core.curriculum, 'update')),
        'sampling (sum tree, gather)': ((replay, 'sample'),),
        'reward weighting': ((learning, 'weighted_rewards'),),
        'update forward (targets, losses)': ((learner, 'update', 'update_tensors'),),
        'backward': ((torch.Tensor, 'backward'),),
        'gradient clipping': ((nn_utils, 'clip_grad_norm_', 'clip_grads_with_norm_'),),
        'finiteness check': ((nn_utils, 'get_total_norm'), (learner, '_finite')),
        'optimizer step': tuple((optimizer, 'step', 'zero_grad') for optimizer in optimizers),
        'target updates': ((learner, 'soft_update'),),
        'priority write-back': ((replay, 'update_priorities'),),
        'statistics (window sums)': ((core, 'learn_one'),),
        'metrics/logging': ((core, 'take_window'),
                            (trainer, '_log_row', '_append_csv', '_tensorboard')),
        'evaluation episodes': ((trainer, 'evaluate_greedy'),),
        'checkpoints': ((trainer, 'save_checkpoint'),),
        'episode records': ((trainer.accumulator, 'add'),),
        'loop (rest)': ((trainer, 'iterate'),),
    }
    for part, places in parts.items():
        for owner, *names in places:
            for name in names:
                timers.patch(owner, name, part)


def release_counts(sections):
    """Return the calls of each kind in the released run: iterations, updates, ..."""
    c = sections['training']
    total, b = 1_200_000, c.num_worlds
    iterations = total // b
    updates = int((total - c.learning_starts) * c.update_to_data_ratio)
    return {'iterations': iterations, 'updates': updates,
            'evaluations': total // c.eval_every + (total % c.eval_every != 0) or 1,
            'log rows': total // c.log_every,
            'checkpoints': total // 400_000 + (total % 400_000 != 0)}


UNIT = {'evaluation episodes': 'evaluations', 'metrics/logging': 'log rows',
        'checkpoints': 'checkpoints'}
PER_UPDATE = ('sampling (sum tree, gather)', 'reward weighting',
              'update forward (targets, losses)', 'backward', 'gradient clipping',
              'finiteness check', 'optimizer step', 'target updates', 'priority write-back',
              'statistics (window sums)')


def profile(sets, steps, tree=REPO):
    """Run the loop past learning_starts, timed; return the table and the run's facts."""
    files = [tree / name for name in RELEASE]
    sections = resolve_sections(files, ['training.device=cpu', *sets])
    c = sections['training']
    warm = c.learning_starts + 16 * c.num_worlds
    total = warm + steps
    # One evaluation, one log row and one checkpoint in the timed part (scaled below); the
    # schedules (epsilon aside) are those of the released budget.
    sets = [f'training.eval_every={total}', f'training.log_every={steps // 4}',
            f'training.checkpoint_every={total}', *sets]
    counted = resolve_sections(files, ['training.device=cpu', *sets])
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(counted, Path(tmp))
        timers = Timers()
        instrument(timers, trainer)
        trainer.config = dataclasses.replace(trainer.config, total_env_steps=total)
        while trainer.env_steps < warm:
            trainer.iterate()
        timers.reset()
        updates = trainer.learner.updates
        start_cpu, start = time.process_time(), time.perf_counter()
        trainer.run()
        cpu, wall = time.process_time() - start_cpu, time.perf_counter() - start
        updates = trainer.learner.updates - updates
        kernel = trainer.world.kernel
    counts = release_counts(sections)
    rows = []
    for part, entry in timers.parts.items():
        unit = UNIT.get(part, 'updates' if part in PER_UPDATE else 'iterations')
        per_call_unit = entry['calls'] if unit != 'iterations' else max(1, steps // c.num_worlds)
        if part in PER_UPDATE or part in ('backward',):
            per_call_unit = max(1, updates)
        scale = counts[unit] / per_call_unit
        rows.append({'part': part, 'calls': entry['calls'], 'per': unit,
                     'cpu_ms_per': 1e3 * entry['cpu_s'] / per_call_unit,
                     'wall_ms_per': 1e3 * entry['wall_s'] / per_call_unit,
                     'release_run_cpu_s': entry['cpu_s'] * scale,
                     'release_run_wall_s': entry['wall_s'] * scale})
    rows.sort(key=lambda row: -row['release_run_cpu_s'])
    total_cpu = sum(row['release_run_cpu_s'] for row in rows)
    for row in rows:
        row['share'] = row['release_run_cpu_s'] / total_cpu
    return {'rows': rows, 'timed_env_steps': steps, 'timed_updates': updates,
            'timed_cpu_s': cpu, 'timed_wall_s': wall, 'env_steps_per_s': steps / wall,
            'updates_per_s': updates / wall, 'world_kernel': kernel,
            'release_counts': counts, 'release_run_cpu_s': total_cpu}


def table(result):
    """Return the Markdown table of a profile."""
    lines = ['| part | per | CPU ms each | wall ms each | CPU s in a 1.2e6 run | share |',
             '|---|---|---:|---:|---:|---:|']
    for row in result['rows']:
        per = {'log rows': 'log row', 'updates': 'update', 'iterations': 'iteration',
               'evaluations': 'evaluation', 'checkpoints': 'checkpoint'}[row['per']]
        lines.append(f"| {row['part']} | {per} | {row['cpu_ms_per']:.3f} | "
                     f"{row['wall_ms_per']:.3f} | "
                     f"{row['release_run_cpu_s']:.0f} | {100 * row['share']:.1f} % |")
    lines.append(f"| **total** | | | | **{result['release_run_cpu_s']:.0f}** | 100 % |")
    return '\n'.join(lines)


def main(argv=None):
    """Profile, print the table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--steps', type=int, default=8000,
                        help='env steps timed past learning_starts')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE')
    parser.add_argument('--tree', type=Path, default=REPO,
                        help="whose config files (a previous revision's worktree, its "
                             'packages put first on PYTHONPATH by the caller)')
    parser.add_argument('--json', type=Path)
    args = parser.parse_args(argv)
    result = profile(args.set, args.steps, args.tree.resolve())
    result.update({'command': 'uav_bench profile ' + ' '.join(
        sys.argv[1:] if argv is None else argv), 'date': time.strftime('%Y-%m-%d'),
        'cpu': cpu_model(), 'torch_threads': torch.get_num_threads(), 'sets': args.set,
        'tree': str(args.tree), 'load_average': os.getloadavg()})
    print(table(result))
    print(f"timed: {result['timed_env_steps']} env steps, {result['timed_updates']} updates in "
          f"{result['timed_wall_s']:.1f} s wall ({result['timed_cpu_s']:.1f} s CPU): "
          f"{result['env_steps_per_s']:.0f} env-steps/s, {result['updates_per_s']:.1f} "
          f"updates/s; world kernel {result['world_kernel']}")
    write_json(args.json, result)
    return 0


if __name__ == '__main__':
    sys.exit(main())
