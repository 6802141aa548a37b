"""The ``learner`` section: hyperparameters of the CTDE update (``uav_trainer.learner``)."""

import dataclasses

from uav_common.params import build_config, check

TEACHERS = ('none', 'safe_greedy', 'spacing_coop', 'fixed_pair')
"""The values of ``learner.teacher``: none (the paper's learner) or a heuristic's name."""


@dataclasses.dataclass(frozen=True)
class LearnerConfig:
    """Hyperparameters of the CTDE update."""

    gamma: float = 0.95
    """*paper*: discount factor."""
    actor_lr: float = 4e-4
    """*paper*: Adam learning rate of the actors."""
    critic_lr: float = 3e-4
    """*paper*: Adam learning rate of the critic."""
    batch_size: int = 320
    """*paper*: minibatch size."""
    tau: float = 0.01
    """*paper*: Polyak rate of the target networks."""
    target_update_every: int = 200
    """*paper*: steps between two Polyak steps, counted on target_update_clock."""
    target_update_clock: str = 'env_steps'
    """What target_update_every counts: 'env_steps' (the paper's clock) or 'updates'."""
    advantage_weight: float = 0.5
    """lambda: weight of the global advantage A in the actor target (paper: a hyperparameter)."""
    critic: str = 'v'
    """'v' = the paper's centralized critic V_phi(s), trained on R_t, feeding lambda A and the
    replay's priorities; 'none' = no critic update (independent double-DQN actors on their
    r_i, priorities from their TD errors alone: the ablation of what the critic buys; needs
    advantage_weight 0)."""
    actor_hidden: tuple[int, ...] = (128, 128)
    """Hidden layer widths of every actor MLP."""
    critic_hidden: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the critic MLP."""
    huber_delta: float = 1.0
    """Huber loss threshold between the quadratic and the linear part."""
    max_grad_norm: float = 10.0
    """Gradient norm clip of each optimizer step (0: no clipping)."""
    per_alpha: float = 0.6
    """Priority exponent of the replay (Schaul et al.'s proportional variant)."""
    per_beta_start: float = 0.4
    """Initial importance-sampling exponent, annealed linearly to per_beta_end."""
    per_beta_end: float = 1.0
    """Final importance-sampling exponent (reached at the end of training)."""
    per_epsilon: float = 1e-3
    """Added to every |TD error| so that no transition has zero priority."""
    n_step: int = 1
    """*paper*: 1, one-step targets; n > 1 bootstraps after n steps (``uav_trainer.n_step``)."""
    dueling: bool = False
    """*paper*: false, a plain MLP Q head; true: Q = V + A - mean(A) (Wang et al.'s dueling)."""
    teacher: str = 'none'
    """*paper*: 'none'. A heuristic's name (safe_greedy, spacing_coop, fixed_pair): in-process
    training labels every stored transition with that heuristic's actions (the trainer sees
    the world; the actors still fly on o_i alone) and the actors' loss adds a large-margin
    term (Hester et al.'s DQfD): max_a [Q_i(o_i, a) + margin [a != a_E]] - Q_i(o_i, a_E)."""
    teacher_margin: float = 0.8
    """The margin of the teacher term: how far Q(o, a_E) must stand above every other action."""
    teacher_weight: float = 1.0
    """Weight of the teacher term at the start, moved linearly to teacher_weight_end."""
    teacher_weight_end: float = 0.0
    """Weight of the teacher term from teacher_fraction of the budget on."""
    teacher_fraction: float = 0.5
    """Fraction of training.total_env_steps over which the teacher's weight moves."""
    fused_adam: bool = False
    """Adam: false, for-each (the per-tensor loop's bits); true, fused (faster, to rounding)."""

    def __post_init__(self):
        """Check ranges; a bad value is a ConfigError naming the field."""
        check(0 <= self.gamma < 1, 'gamma', 'must be in [0, 1)')
        for key in ('actor_lr', 'critic_lr', 'huber_delta'):
            check(getattr(self, key) > 0, key, 'must be > 0')
        check(self.batch_size >= 1, 'batch_size', 'must be >= 1')
        check(0 < self.tau <= 1, 'tau', 'must be in (0, 1]')
        check(self.target_update_every >= 1, 'target_update_every', 'must be >= 1')
        check(self.target_update_clock in ('env_steps', 'updates'), 'target_update_clock',
              f"must be 'env_steps' or 'updates', got {self.target_update_clock!r}")
        check(self.advantage_weight >= 0, 'advantage_weight', 'must be >= 0')
        check(self.critic in ('v', 'none'), 'critic', "must be 'v' or 'none'")
        check(self.critic == 'v' or self.advantage_weight == 0, 'critic',
              "'none' needs learner.advantage_weight 0 (no critic, no advantage)")
        for key in ('actor_hidden', 'critic_hidden'):
            check(len(getattr(self, key)) >= 1 and min(getattr(self, key)) >= 1, key,
                  'needs at least one layer of width >= 1')
        check(self.max_grad_norm >= 0, 'max_grad_norm', 'must be >= 0')
        check(self.per_alpha >= 0, 'per_alpha', 'must be >= 0')
        check(0 <= self.per_beta_start <= 1 and 0 <= self.per_beta_end <= 1, 'per_beta_start',
              'beta must be in [0, 1]')
        check(self.per_epsilon > 0, 'per_epsilon', 'must be > 0')
        check(self.n_step >= 1, 'n_step', 'must be >= 1')
        check(self.teacher in TEACHERS, 'teacher',
              f'must be one of {", ".join(TEACHERS)}, got {self.teacher!r}')
        check(self.teacher == 'none' or self.n_step == 1, 'teacher',
              'is not combined with n_step > 1 (the labels of an n-step window)')
        check(self.teacher_margin >= 0, 'teacher_margin', 'must be >= 0')
        for key in ('teacher_weight', 'teacher_weight_end'):
            check(getattr(self, key) >= 0, key, 'must be >= 0')
        check(0 < self.teacher_fraction <= 1, 'teacher_fraction', 'must be in (0, 1]')


def load_learner_config(values):
    """Build a LearnerConfig from the ``learner:`` mapping of a parameter file."""
    return build_config(LearnerConfig, values, 'learner')
