"""
The one learning path: transitions -> prioritized replay -> owed updates -> the learner.

In-process training (``uav_trainer.training``), the trainer node and offline training from
bags (``uav_trainer.bag_training``) all hand each tick's transitions to ``LearningCore.add``
and pay the updates it owes with ``learn_one``/``learn_owed``, so the three cannot drift
apart. What the core owns, and all three share:

* **The update-to-data ratio** ``training.update_to_data_ratio``: learner updates per
  environment step, counted from ``training.learning_starts``, whatever the number of
  worlds per tick (1/16: one update per iteration of 16 worlds).
* **Reward terms, weighted when sampled.** The replay stores the unweighted terms of R_t
  and r_i (``reward_terms.GLOBAL_TERMS``, ``INDIVIDUAL_TERMS``); each sampled batch is
  weighted with the curriculum's current weights (``reward_terms.weighted_rewards``), so a change
  of weights never leaves stale rewards in the buffer.
* **The curriculum** (``uav_trainer.curriculum``), fed each tick's mean P_col.
* **The target clock**: every update tells the learner how many env steps were collected,
  and the learner's Polyak steps follow ``learner.target_update_every`` env steps.
* **A teacher** (``learner.teacher``; 'none' is the paper's learner): each transition then
  carries ``teacher_actions``, the named heuristic's actions at s (labelled by the caller,
  which must see the world: in-process training), stored in the replay, and the learner
  adds its large-margin term with the weight of ``teacher_weight_now``.
* **n-step returns** (``learner.n_step`` > 1; 1 is the paper's one-step target): each
  world's steps are folded into n-step transitions (``uav_trainer.n_step``) before the
  replay, which then also stores each one's ``discount`` gamma^m.
"""

import math

import numpy as np
import torch
from uav_agent.schedules import linear_schedule
from uav_common.reward_terms import (GLOBAL_TERMS, INDIVIDUAL_TERMS, WEIGHT_NAMES,
                                     weighted_rewards)
from uav_trainer.curriculum import HomeostaticController
from uav_trainer.learner import CTDELearner, STAT_NAMES
from uav_trainer.n_step import NStepAssembler
from uav_trainer.replay import PrioritizedReplay

TRANSITION_KEYS = ('state', 'observations', 'actions', 'global_terms', 'individual_terms',
                   'next_state', 'next_observations', 'next_action_mask', 'terminated')
"""What ``LearningCore.add`` takes, batch-first (one row per world); with ``learner.n_step``
> 1 also ``truncated`` (where episodes end)."""
_P_COL = GLOBAL_TERMS.index('collision_penalty')


def resolve_device(name):
    """Return the torch device for 'auto', 'cpu' or 'cuda' (cuda must then exist)."""
    if name == 'auto':
        return 'cuda' if torch.cuda.is_available() else 'cpu'
    if name == 'cuda' and not torch.cuda.is_available():
        raise ValueError('training.device is cuda but no CUDA device is available')
    return name


def make_replay(world_config, train_config, learner_config):
    """Return the prioritized replay of one transition per world step (the learner's input)."""
    wc = world_config
    n, a = wc.num_uavs, wc.num_actions
    fields = {
        'state': ((wc.state_dim,), np.float32),
        'observations': ((n, wc.obs_dim), np.float32),
        'actions': ((n,), np.int64),
        'global_terms': ((len(GLOBAL_TERMS),), np.float32),
        'individual_terms': ((n, len(INDIVIDUAL_TERMS)), np.float32),
        'next_state': ((wc.state_dim,), np.float32),
        'next_observations': ((n, wc.obs_dim), np.float32),
        'next_action_mask': ((n, a), bool),
        'terminated': ((), bool),
    }
    if learner_config.n_step > 1:
        fields['discount'] = ((), np.float32)  # gamma^m of an m-step transition
    if learner_config.teacher != 'none':
        fields['teacher_actions'] = ((n,), np.int64)
    return PrioritizedReplay(train_config.buffer_size, fields, alpha=learner_config.per_alpha,
                             epsilon=learner_config.per_epsilon, seed=train_config.seed + 1)


def empty_window(num_agents):
    """Return empty sums of the learner's statistics between two log rows."""
    return {'records': [], 'updates': 0, 'stats': None, 'teacher': None, 'teacher_updates': 0}


class LearningCore:
    """Replay, learner, curriculum and the update-to-data accounting of one training run."""

    def __init__(self, world_config, learner_config, train_config, curriculum_config,
                 device='cpu', teacher_labels=False):
        """
        Build the learner (initial weights from ``training.seed``), replay and curriculum.

        :param world_config: a WorldConfig (dimensions and the initial reward weights).
        :param teacher_labels: whether the caller labels transitions with
            ``teacher_actions`` (in-process training does); with ``learner.teacher`` set
            and no labels this is a ValueError.
        """
        wc, c = world_config, train_config
        if learner_config.teacher != 'none' and not teacher_labels:
            raise ValueError(
                f'learner.teacher is {learner_config.teacher!r}, but this trainer has no '
                'teacher labels: only in-process training (uav_train) sees the world to '
                'label transitions; /transition and bags carry none (set learner.teacher=none)')
        self.world_config, self.learner_config, self.config = wc, learner_config, c
        self.learner = CTDELearner(learner_config, wc.num_uavs, wc.obs_dim, wc.state_dim,
                                   wc.num_actions, device=device, seed=c.seed)
        self.replay = make_replay(wc, c, learner_config)
        self.n_step = (NStepAssembler(learner_config.n_step, learner_config.gamma)
                       if learner_config.n_step > 1 else None)
        initial = {k: getattr(wc, k) for k in WEIGHT_NAMES}
        self.curriculum = HomeostaticController(curriculum_config, initial, c.total_env_steps)
        self.env_steps = 0
        self.learned_env_steps = 0  # env steps stored once learning started: they owe updates
        self.attempted = 0  # updates tried (a skipped non-finite batch is still paid)
        self.window = empty_window(wc.num_uavs)

    # ---------------------------------------------------------------- data in
    def add(self, batch):
        """
        Store one tick's transitions (all worlds), update statistics and the curriculum.

        :param batch: mapping of every name in TRANSITION_KEYS, batch-first; ``actions``
            as applied after the safety mask.
        """
        size = len(batch['terminated'])
        if self.n_step is None:
            self.replay.add({k: batch[k] for k in self._stored_keys()})
        else:
            folded = self.n_step.add(batch)
            if len(folded['terminated']):
                self.replay.add(folded)
        self.learner.observe(batch['next_state'], batch['next_observations'])
        self.curriculum.update(self.env_steps, float(np.mean(batch['global_terms'][:, _P_COL])))
        self.env_steps += size
        if self.env_steps >= self.config.learning_starts:
            self.learned_env_steps += size

    def add_ticks(self, batches):
        """
        Store several ticks' transitions, oldest first: as ``add`` on each, in one pass.

        The replay gets them in the same order and the curriculum and the counters see each
        tick as ``add`` does; the normalisation statistics take them as one batch (equal up
        to rounding). The trainer node drains its queue of received ticks this way: one
        tick at a time cost more than ticks arrive at small B on two shared cores, and the
        learner then never got its turn.
        """
        if len(batches) == 1 or self.n_step is not None:
            for batch in batches:
                self.add(batch)
            return
        joined = {k: np.concatenate([batch[k] for batch in batches])
                  for k in self._stored_keys()}
        self.replay.add(joined)
        self.learner.observe(joined['next_state'], joined['next_observations'])
        for batch in batches:
            size = len(batch['terminated'])
            self.curriculum.update(self.env_steps,
                                   float(np.mean(batch['global_terms'][:, _P_COL])))
            self.env_steps += size
            if self.env_steps >= self.config.learning_starts:
                self.learned_env_steps += size

    def _stored_keys(self):
        """Return the keys a transition brings to the replay (with a teacher, its labels)."""
        if self.learner_config.teacher == 'none':
            return TRANSITION_KEYS
        return TRANSITION_KEYS + ('teacher_actions',)

    @property
    def owed(self):
        """Return the updates owed: ratio x env steps since learning started, minus paid."""
        due = math.floor(self.learned_env_steps * self.config.update_to_data_ratio + 1e-9)
        return max(0, due - self.attempted) if len(self.replay) else 0

    # --------------------------------------------------------------- learning
    def beta(self):
        """Importance-sampling exponent at the current env step."""
        lc = self.learner_config
        return linear_schedule(lc.per_beta_start, lc.per_beta_end,
                               self.config.total_env_steps, self.env_steps)

    def teacher_weight_now(self):
        """Weight of the teacher's term at the current env step (0 without a teacher)."""
        lc = self.learner_config
        if lc.teacher == 'none':
            return 0.0
        return linear_schedule(lc.teacher_weight, lc.teacher_weight_end,
                               lc.teacher_fraction * self.config.total_env_steps,
                               self.env_steps)

    def reward_weights(self):
        """Return the weights a sampled batch's reward terms get now (the curriculum's)."""
        return self.curriculum.weights()

    def learn_one(self):
        """
        Run one learner update on a prioritized batch, its terms weighted now.

        :return: False if the learner skipped the batch (non-finite loss or gradient).
        """
        self.attempted += 1
        sample = self.replay.sample(self.learner_config.batch_size, self.beta())
        data = dict(sample.data)
        global_reward, individual = weighted_rewards(data.pop('global_terms'),
                                                     data.pop('individual_terms'),
                                                     self.reward_weights())
        data['global_reward'], data['individual_rewards'] = global_reward, individual
        result = self.learner.update_tensors(data, sample.weights, env_steps=self.env_steps,
                                             teacher_weight=self.teacher_weight_now())
        if result['skipped']:
            return False
        self.replay.update_priorities(sample.indices, result['td_errors'])
        window = self.window
        window['updates'] += 1
        # Summed as tensors: read as numbers once per log row (take_window).
        window['stats'] = (result['stats'] if window['stats'] is None
                           else window['stats'].add_(result['stats']))
        if 'teacher' in result:
            window['teacher_updates'] += 1
            window['teacher'] = (result['teacher'] if window['teacher'] is None
                                 else window['teacher'].add_(result['teacher']))
        return True

    def learn_owed(self):
        """Pay every owed update."""
        while self.owed:
            self.learn_one()

    def take_window(self):
        """Return the statistics since the last call as means, and start a new window."""
        window, self.window = self.window, empty_window(self.world_config.num_uavs)
        updates = window['updates']
        stats = {'train/updates': self.learner.updates,
                 'train/soft_updates': self.learner.soft_updates,
                 'train/skipped_batches': self.learner.skipped_batches,
                 'train/beta': self.beta(),
                 'curriculum/collision_ema': (self.curriculum.ema
                                              if self.curriculum.ema is not None else math.nan),
                 'curriculum/set_point': self.curriculum.set_point()}
        stats.update({f'curriculum/{k}': v for k, v in self.curriculum.weights().items()})
        if updates:
            sums = window['stats'].tolist()
            means = dict(zip(STAT_NAMES, sums))
            stats.update({'losses/critic': means['critic_loss'] / updates,
                          'losses/actor': means['actor_loss'] / updates,
                          'train/value': means['value'] / updates,
                          'train/advantage': means['advantage'] / updates,
                          'train/q_abs': means['q_abs'] / updates})
            for i, loss in enumerate(sums[len(STAT_NAMES):]):
                stats[f'agent_{i}/q_loss'] = loss / updates
        if window['teacher_updates']:
            loss, agreement = window['teacher'].tolist()
            stats['losses/teacher'] = loss / window['teacher_updates']
            stats['train/teacher_agreement'] = agreement / window['teacher_updates']
        if self.learner_config.teacher != 'none':
            stats['train/teacher_weight'] = self.teacher_weight_now()
        return stats, window['records']

    def restart_counting(self):
        """Count env steps, owed updates, the target clock and the curriculum from zero."""
        self.env_steps = self.learned_env_steps = self.attempted = 0
        self.learner.clock = None
        config, initial = self.curriculum.config, self.curriculum.initial
        self.curriculum = HomeostaticController(config, initial, self.config.total_env_steps)

    # ------------------------------------------------------------ checkpoints
    def state_dict(self):
        """Return the learner, replay, curriculum and counters (for a checkpoint)."""
        state = {'learner': self.learner.state_dict(), 'replay': self.replay.state_dict(),
                 'curriculum': self.curriculum.state_dict(), 'env_steps': self.env_steps,
                 'learned_env_steps': self.learned_env_steps, 'attempted': self.attempted}
        if self.n_step is not None:
            state['n_step'] = self.n_step.state_dict()
        return state

    def load_state_dict(self, state, replay=True):
        """Restore ``state_dict``'s content (without the replay when ``replay`` is False)."""
        self.learner.load_state_dict(state['learner'])
        if replay:
            self.replay.load_state_dict(state['replay'])
        self.curriculum.load_state_dict(state['curriculum'])
        # A resumed run may have a new budget: the curriculum, like epsilon and beta,
        # follows the budget of this run (enabled after enable_fraction of it).
        self.curriculum.enable_step = math.ceil(
            self.curriculum.config.enable_fraction * self.config.total_env_steps)
        self.env_steps = int(state['env_steps'])
        self.learned_env_steps = int(state['learned_env_steps'])
        self.attempted = int(state['attempted'])
        if self.n_step is not None and replay and 'n_step' in state:
            self.n_step.load_state_dict(state['n_step'])


class ValueCalibration:
    """
    An ``evaluate`` observer: the critic's V(s_0) against the episodes' Monte-Carlo return.

    Each episode's return is sum_t gamma^t R_t under the reward ``weights`` the learner
    uses now (from the step's reward terms); ``result()`` gives the means over episodes.
    """

    def __init__(self, learner, weights):
        """Watch episodes for ``learner``'s critic, with the learner's current ``weights``."""
        self.learner, self.weights = learner, weights
        self.values, self.returns = [], []

    @torch.no_grad()
    def reset(self, ids, current):
        """Start a batch of episodes: V(s_0) of each."""
        state = torch.as_tensor(current.state, device=self.learner.device)
        self.values.extend(self.learner.critic(state).cpu().numpy().tolist())
        self._return = np.zeros(len(ids))
        self._discount = np.ones(len(ids))
        self._running = np.ones(len(ids), dtype=bool)
        self.returns.append(self._return)

    def step(self, ids, step):
        """Add one step's discounted reward to the episodes still running."""
        reward, _ = weighted_rewards(step.info['global_terms'], step.info['individual_terms'],
                                     self.weights)
        self._return += np.where(self._running, self._discount * reward, 0.0)
        self._discount *= self.learner.config.gamma
        self._running &= ~(step.terminated | step.truncated)

    def result(self):
        """Return ``{'value_s0', 'mc_return', 'value_calibration'}`` (value / return)."""
        value = float(np.mean(self.values))
        mc_return = float(np.concatenate(self.returns).mean())
        return {'value_s0': value, 'mc_return': mc_return,
                'value_calibration': value / mc_return if mc_return else math.nan}
