# Training of uav-relay-marl (uav_train, trainer_node), its curriculum too.
# Pairs with world.yaml. Values marked *paper* are the paper's (Table I); the others are ours.
# Regenerate from the dataclass defaults: python -m uav_common.default_config train.yaml PATH
/**:
  ros__parameters:
    learner:
      # *paper*: discount factor.
      gamma: 0.95
      # *paper*: Adam learning rate of the actors.
      actor_lr: 0.0004
      # *paper*: Adam learning rate of the critic.
      critic_lr: 0.0003
      # *paper*: minibatch size.
      batch_size: 320
      # *paper*: Polyak rate of the target networks.
      tau: 0.01
      # *paper*: steps between two Polyak steps, counted on target_update_clock.
      target_update_every: 200
      # What target_update_every counts: 'env_steps' (the paper's clock) or 'updates'.
      target_update_clock: env_steps
      # lambda: weight of the global advantage A in the actor target (paper: a hyperparameter).
      advantage_weight: 0.5
      # 'v' = the paper's centralized critic V_phi(s), trained on R_t, feeding lambda A and the
      # replay's priorities; 'none' = no critic update (independent double-DQN actors on their
      # r_i, priorities from their TD errors alone: the ablation of what the critic buys; needs
      # advantage_weight 0).
      critic: v
      # Hidden layer widths of every actor MLP.
      actor_hidden: [128, 128]
      # Hidden layer widths of the critic MLP.
      critic_hidden: [256, 256]
      # Huber loss threshold between the quadratic and the linear part.
      huber_delta: 1.0
      # Gradient norm clip of each optimizer step (0: no clipping).
      max_grad_norm: 10.0
      # Priority exponent of the replay (Schaul et al.'s proportional variant).
      per_alpha: 0.6
      # Initial importance-sampling exponent, annealed linearly to per_beta_end.
      per_beta_start: 0.4
      # Final importance-sampling exponent (reached at the end of training).
      per_beta_end: 1.0
      # Added to every |TD error| so that no transition has zero priority.
      per_epsilon: 0.001
      # *paper*: 1, one-step targets; n > 1 bootstraps after n steps (``uav_trainer.n_step``).
      n_step: 1
      # *paper*: false, a plain MLP Q head; true: Q = V + A - mean(A) (Wang et al.'s dueling).
      dueling: false
      # *paper*: 'none'. A heuristic's name (safe_greedy, spacing_coop, fixed_pair): in-process
      # training labels every stored transition with that heuristic's actions (the trainer sees
      # the world; the actors still fly on o_i alone) and the actors' loss adds a large-margin
      # term (Hester et al.'s DQfD): max_a [Q_i(o_i, a) + margin [a != a_E]] - Q_i(o_i, a_E).
      teacher: none
      # The margin of the teacher term: how far Q(o, a_E) must stand above every other action.
      teacher_margin: 0.8
      # Weight of the teacher term at the start, moved linearly to teacher_weight_end.
      teacher_weight: 1.0
      # Weight of the teacher term from teacher_fraction of the budget on.
      teacher_weight_end: 0.0
      # Fraction of training.total_env_steps over which the teacher's weight moves.
      teacher_fraction: 0.5
      # Adam: false, for-each (the per-tensor loop's bits); true, fused (faster, to rounding).
      fused_adam: false
    training:
      # *paper*: environment steps of the whole run (summed over worlds).
      total_env_steps: 1200000
      # B: worlds stepped together per iteration (per tick of a mission through the graph).
      num_worlds: 16
      # Learner updates per environment step (1/16: one per iteration of 16 worlds), any B.
      update_to_data_ratio: 0.0625
      # Environment steps collected before the first update.
      learning_starts: 10000
      # Replay capacity, in transitions.
      buffer_size: 200000
      # Initial exploration rate.
      epsilon_start: 1.0
      # *paper*: final exploration rate.
      epsilon_end: 0.05
      # Fraction of the run over which epsilon decays linearly.
      epsilon_fraction: 0.5
      # Seed of the run (world, networks, exploration, replay; a mission's worlds).
      seed: 0
      # Environment steps between two rows of metrics.csv.
      log_every: 5000
      # Environment steps between two greedy evaluations (also done at the end).
      eval_every: 50000
      # Episodes per greedy evaluation (the same seeds every time).
      eval_episodes: 16
      # Seed of the evaluation episodes (shared with the baselines' evaluation).
      eval_seed: 1000
      # Environment steps between two checkpoints (also one at the end).
      checkpoint_every: 100000
      # 'cpu', 'cuda' or 'auto' (cuda when available).
      device: auto
      # uav_train's torch threads (0: torch's default); trainer_node sets its own.
      torch_threads: 1
      # uav_train: 2 runs an update's critic half on a thread beside the actors' (same bits).
      update_threads: 1
    curriculum:
      # Run the controller at all (off: the world's initial weights throughout).
      enabled: true
      # *paper*: fraction of the training steps after which the controller starts.
      enable_fraction: 0.8
      # 'measured': set_point_margin x the P_col average at the start; 'fixed': set_point.
      set_point_mode: measured
      # Measured mode: the set point is this times the swarm's P_col average at the start.
      set_point_margin: 1.25
      # Fixed mode: the P_col moving average the swarm may keep (risk it may take).
      set_point: 0.1
      # Log-weight change per 100 updates per unit of relative error (an integral gain).
      gain: 0.05
      # Decay of the moving average of P_col (about 100 steps of memory).
      ema_decay: 0.99
      # Lowest factor the safety weights may fall to, relative to their initial values.
      min_scale: 0.25
      # Highest factor the safety and throughput weights may rise to.
      max_scale: 4.0
