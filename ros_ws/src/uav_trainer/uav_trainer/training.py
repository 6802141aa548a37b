"""
In-process CTDE training over the batched world: collect, learn, log, evaluate, save.

One iteration steps all B worlds once (B environment steps) with epsilon-greedy actors and
hands the transitions (the actions as applied after the safety mask, the reward *terms*)
to the one learning path (``uav_trainer.learning.LearningCore``), which stores them, feeds
the curriculum and owes ``update_to_data_ratio`` learner updates per env step once
``learning_starts`` steps are stored; they are paid at once. Everything that shapes the
future (networks, optimizers, replay, world, random generators, curriculum) is in the
checkpoint, so a resumed run continues bit for bit like an uninterrupted one.
"""

import math
from pathlib import Path
import time

import numpy as np
import torch
from uav_agent.baselines import make_baseline
from uav_agent.schedules import linear_schedule
from uav_common.params import config_to_params
from uav_common.policy_interface import PolicyView
from uav_relay_sim.episode_metrics import EpisodeAccumulator, METRIC_KEYS
from uav_relay_sim.evaluation import evaluate
from uav_relay_sim.world import RelayWorld
from uav_trainer.checkpoint_io import load_checkpoint, save_atomic, to_arrays, to_tensors
from uav_trainer.checkpoints import CHECKPOINT_FORMATS, checkpoint_payload, load_core
from uav_trainer.learning import LearningCore, resolve_device, ValueCalibration
from uav_trainer.metrics_log import append_row, metric_columns, truncate_rows
from uav_trainer.policy_file import GreedyActorPolicy, save_policy
from uav_trainer.q_network import epsilon_greedy


def set_torch_threads(count):
    """
    Run torch's operations on ``count`` threads (0: leave torch's default).

    One by default (``training.torch_threads``): the update's operations take a few hundred
    microseconds each, and a pool of two on two cores shared with anything else waits on
    a descheduled thread at every one of them (``docs/learner_speed.md``).

    :raises ValueError: naming the count, if torch refuses it.
    """
    if count == 0 or count == torch.get_num_threads():
        return
    try:
        torch.set_num_threads(count)
    except (RuntimeError, ValueError) as error:
        raise ValueError(f'training.torch_threads={count} cannot be set: {error}') from None


class Trainer:
    """Owns the world, the learner, the replay and the run folder of one training run."""

    labels_transitions = True
    """Whether ``iterate`` labels transitions for ``learner.teacher`` (it sees the world)."""

    def __init__(self, sections, run_dir, progress=None):
        """
        Set a run up from its config sections.

        :param sections: ``{'world': WorldConfig, 'learner': LearnerConfig, 'training':
            TrainConfig, 'curriculum': CurriculumConfig, 'baselines': BaselineConfig}``.
        :param run_dir: folder of the run (created).
        :param progress: optional callable ``(env_steps, total, status_text)``.
        """
        self.sections = sections
        self.world_config = sections['world']
        self.learner_config = sections['learner']
        self.config = sections['training']
        self.run_dir = Path(run_dir)
        self.progress = progress
        c, wc = self.config, self.world_config
        self.device = resolve_device(c.device)
        set_torch_threads(c.torch_threads)
        self.world = RelayWorld(wc, c.num_worlds)
        teacher = self.learner_config.teacher
        self.teacher = None if teacher == 'none' or not self.labels_transitions else (
            make_baseline(teacher, wc, sections['baselines'], c.seed))
        self.core = LearningCore(wc, self.learner_config, c, sections['curriculum'],
                                 device=self.device, teacher_labels=self.teacher is not None)
        self.learner, self.replay = self.core.learner, self.core.replay
        self.learner.update_threads = c.update_threads
        self.curriculum = self.core.curriculum
        self.generator = torch.Generator().manual_seed(c.seed + 2)
        self.iteration = 0
        self.episodes = 0
        self.accumulator = EpisodeAccumulator(c.num_worlds)
        self.current = self.world.reset(c.seed)
        self.wall_offset = 0.0
        self.columns = metric_columns(wc.num_uavs)

    @property
    def env_steps(self):
        """Environment steps collected so far (summed over worlds)."""
        return self.core.env_steps

    # --------------------------------------------------------------- the loop
    def epsilon(self):
        """Exploration rate at the current step."""
        c = self.config
        return linear_schedule(c.epsilon_start, c.epsilon_end,
                               c.epsilon_fraction * c.total_env_steps, self.env_steps)

    def beta(self):
        """Importance-sampling exponent at the current step."""
        return self.core.beta()

    def iterate(self):
        """Step every world once, store the transitions, learn; return finished episodes."""
        observations, mask = self.current.observations, self.current.action_mask
        q_values = self.learner.act(observations).cpu()
        actions = epsilon_greedy(q_values, torch.as_tensor(mask), self.epsilon(),
                                 self.generator).numpy()
        state = self.current.state
        labels = {} if self.teacher is None else {'teacher_actions': self._teacher_labels()}
        step = self.world.step(actions)
        self.core.add({
            'state': state, 'observations': observations,
            'actions': step.info['applied_actions'],
            'global_terms': step.info['global_terms'],
            'individual_terms': step.info['individual_terms'], 'next_state': step.state,
            'next_observations': step.observations, 'next_action_mask': step.action_mask,
            'terminated': step.terminated, 'truncated': step.truncated, **labels,
        })
        self.iteration += 1
        records = self.accumulator.add(step)
        self.episodes += len(records)
        self.core.window['records'].extend(records)
        done = step.terminated | step.truncated
        self.current = self.world.reset_worlds(done) if done.any() else step
        self.core.learn_owed()
        return records

    def _teacher_labels(self):
        """Return the teacher's actions now, or zeros once its weight stays 0 (unused)."""
        lc = self.learner_config
        if lc.teacher_weight_end == 0 and self.core.teacher_weight_now() == 0:
            return np.zeros(self.current.action_mask.shape[:2], dtype=np.int64)
        view = PolicyView(self.current.observations, self.current.action_mask,
                          self.world.snapshot(), self.world)
        return np.asarray(self.teacher(view), dtype=np.int64)

    def evaluate_greedy(self):
        """Fly the current actors greedily on the evaluation episodes; return the summary."""
        policy = GreedyActorPolicy(self.learner.actors.to('cpu'))
        try:
            calibration = ValueCalibration(self.learner, self.core.reward_weights())
            _, summary = evaluate(policy, self.world_config, self.config.eval_episodes,
                                  self.config.eval_seed,
                                  num_worlds=min(self.config.eval_episodes, 64),
                                  observer=calibration)
            summary['calibration'] = calibration.result()
        finally:
            self.learner.actors.to(self.device)
        return summary

    def run(self):
        """Train until ``total_env_steps``; log, evaluate and checkpoint on the way."""
        c = self.config
        self.run_dir.mkdir(parents=True, exist_ok=True)
        writer = self._tensorboard()
        start = time.monotonic() - self.wall_offset
        last_log = time.monotonic()
        steps_at_last_log = self.env_steps
        try:
            while self.env_steps < c.total_env_steps:
                before = self.env_steps
                self.iterate()
                due = lambda every: before // every != self.env_steps // every  # noqa: E731
                final = self.env_steps >= c.total_env_steps
                evaluation = self.evaluate_greedy() if (due(c.eval_every) or final) else None
                if due(c.log_every) or final or evaluation is not None:
                    now = time.monotonic()
                    rate = (self.env_steps - steps_at_last_log) / max(now - last_log, 1e-9)
                    self.wall_offset = now - start
                    row = self._log_row(evaluation, rate)
                    self._append_csv(row)
                    for key, value in row.items():
                        if key not in ('env_steps', 'iteration') and value == value:
                            writer.add_scalar(key, value, self.env_steps)
                    writer.flush()
                    last_log, steps_at_last_log = now, self.env_steps
                    if self.progress:
                        self.progress(self.env_steps, c.total_env_steps, self._status(row))
                if due(c.checkpoint_every) or final:
                    self.save_checkpoint()
        finally:
            writer.close()
        self.save_policy(self.run_dir / 'policy.pt')

    def _status(self, row):
        parts = [f"thr {row['team/throughput_mbps']:.2f} Mbit/s",
                 f"R {row['team/global_reward']:.2f}", f"eps {row['train/epsilon']:.2f}"]
        if not math.isnan(row['eval/throughput_mbps']):
            parts.append(f"greedy thr {row['eval/throughput_mbps']:.2f}")
            parts.append(f"V/MC {row['eval/value_calibration']:.2f}")
        return ', '.join(parts)

    def _log_row(self, evaluation, rate):
        stats, records = self.core.take_window()
        row = {column: math.nan for column in self.columns}
        row.update({'env_steps': self.env_steps, 'iteration': self.iteration,
                    'wall_s': self.wall_offset})
        for key in METRIC_KEYS:
            if records:
                row[f'team/{key}'] = float(np.mean([r[key] for r in records]))
            if evaluation is not None:
                row[f'eval/{key}'] = evaluation[key]['mean']
        if evaluation is not None:
            row.update({f'eval/{k}': v for k, v in evaluation['calibration'].items()})
        row.update(stats)
        row.update({'train/epsilon': self.epsilon(), 'train/episodes': self.episodes,
                    'train/env_steps_per_s': rate})
        return row

    # ----------------------------------------------------------- run folder
    def _append_csv(self, row):
        append_row(self.run_dir / 'metrics.csv', self.columns, row)

    def _tensorboard(self):
        from torch.utils.tensorboard import SummaryWriter
        return SummaryWriter(str(self.run_dir / 'tensorboard'), purge_step=self.env_steps or None)

    def checkpoint_path(self):
        """Return the path of the checkpoint of the current step."""
        return self.run_dir / 'checkpoints' / f'step_{self.env_steps:09d}.pt'

    def save_checkpoint(self):
        """Write the full state atomically to checkpoints/step_<n>.pt and latest.pt."""
        payload = checkpoint_payload(self.core, self.sections, {
            'iteration': self.iteration, 'episodes': self.episodes, 'wall_s': self.wall_offset,
            'world': to_tensors(self.world.state_dict()),
            'generator': self.generator.get_state(),
            'accumulator': to_tensors(self.accumulator.state_dict())})
        path = self.checkpoint_path()
        save_atomic(payload, path)
        save_atomic(payload, self.run_dir / 'checkpoints' / 'latest.pt')
        return path

    def load_checkpoint(self, path):
        """
        Restore a checkpoint of this run's configuration, to continue training from it.

        :raises ValueError: if the file is not a training checkpoint or its configs differ
            from this trainer's (other than the training budget).
        """
        payload = load_checkpoint(path, CHECKPOINT_FORMATS)
        for name, cfg in self.sections.items():
            if name == 'swarm':
                continue  # how the graph runs does not shape in-process training
            current = config_to_params(cfg)
            # A key added after the checkpoint was written held its default then.
            saved = {**config_to_params(type(cfg)()), **payload['configs'].get(name, {})}
            # Neither the budget nor how the same computation runs must match.
            for key in {'training': ('total_env_steps', 'torch_threads', 'update_threads'),
                        'world': ('kernel',)}.get(name, ()):
                saved.pop(key, None)
                current.pop(key, None)
            if saved != current:
                changed = sorted(k for k in set(saved) | set(current)
                                 if saved.get(k) != current.get(k))
                raise ValueError(f'{path}: was trained with other {name} settings '
                                 f'({", ".join(changed)})')
        load_core(self.core, payload)
        self.world.load_state_dict(to_arrays(payload['world']))
        self.current = self.world.current()
        self.generator.set_state(payload['generator'])
        self.accumulator.load_state_dict(to_arrays(payload['accumulator']))
        self.iteration = int(payload['iteration'])
        self.episodes = int(payload['episodes'])
        self.wall_offset = float(payload['wall_s'])
        self._truncate_csv()

    def _truncate_csv(self):
        """Drop metrics rows written after the checkpoint (a crashed run's last rows)."""
        truncate_rows(self.run_dir / 'metrics.csv', self.columns, self.env_steps)

    def save_policy(self, path):
        """Write the actors alone (what execution needs) as a small policy file."""
        save_policy(path, self.learner.actors, config_to_params(self.world_config),
                    extra={'env_steps': self.env_steps, 'seed': self.config.seed})
