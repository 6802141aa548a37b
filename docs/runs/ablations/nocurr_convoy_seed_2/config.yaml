# Resolved config of this training run (uav_train).
/**:
  ros__parameters:
    world:
      # *paper*: side of the square ground area, in m; x and y lie in [0, area_size_m].
      area_size_m: 120.0
      # *paper*: lowest UAV altitude, in m.
      altitude_min_m: 15.0
      # *paper*: highest UAV altitude, in m.
      altitude_max_m: 35.0
      # *paper*: number of UAV relays N_U.
      num_uavs: 5
      # *paper*: number of ground user pairs N_C (a source S_n and a destination D_n each).
      num_pairs: 5
      # *paper*: static jammer positions, flattened (x, y, z) per jammer, in m.
      jammer_positions_m: [2.0, 2.0, 1.5, 8.0, 8.0, 1.5]
      # *paper*: transmit power of every jammer (always on), in W.
      jammer_power_w: 0.5
      # *paper*: alpha in G = d^-alpha (deterministic path loss, no fading).
      path_loss_exponent: 2.0
      # *paper*: bandwidth W of the relay band, in Hz.
      bandwidth_hz: 1230000.0
      # *paper*: the UAV transmit power levels, in W (3 levels x 7 moves = 21 actions).
      power_levels_w: [0.05, 0.12, 0.25]
      # sigma^2, in W: kTB at 290 K over 1.23 MHz (-113 dBm) plus a 9 dB receiver noise figure.
      noise_power_w: 4.0e-14
      # Uplink power of every source user, in W: a handheld/vehicle radio below the UAVs' max.
      user_tx_power_w: 0.1
      # Antenna height of ground users, in m: the jammers' height, a vehicle-mounted antenna.
      user_height_m: 1.5
      # Distances below this count as this in the path loss, in m: keeps d^-alpha finite.
      min_link_distance_m: 1.0
      # Most pairs one UAV relays at once; it shares W equally among them (FDMA).
      max_pairs_per_uav: 5
      # Horizontal distance of one N/S/E/W move, in m: about 4 m/s at 1 s per step.
      move_step_m: 4.0
      # Vertical distance of one up/down move, in m: multirotor climb rates are below cruise.
      climb_step_m: 2.0
      # Simulated time of one step, in s (sets energy per step and /clock).
      step_duration_s: 1.0
      # GCV speed, in m per step, moving by random waypoint (uniform waypoints in the area).
      user_speed_m_per_step: 1.0
      # 'independent' (each user its own random waypoint) or 'convoy' (D_n moves with S_n).
      user_mobility: convoy
      # Convoy mobility: D_n keeps this distance from S_n, in m (a heading drawn per episode).
      convoy_spacing_m: 30.0
      # Steps per episode; an episode that reaches it is truncated (bootstrapping is valid).
      episode_length: 100
      # UAV battery energy at reset, in J: enough for one episode of continuous climbing.
      battery_capacity_j: 20000.0
      # Power drawn when hovering, in W (every step costs at least this times the step).
      hover_power_w: 100.0
      # Extra power of a horizontal move, in W.
      move_power_w: 40.0
      # Extra power of a climb, in W (a descent costs only hover power).
      climb_power_w: 80.0
      # Two UAVs closer than this, in m, have collided; the safety mask never lets that happen.
      collision_distance_m: 5.0
      # UAV pairs closer than this, in m, pay a collision-risk penalty rising to 1 at contact.
      risk_distance_m: 15.0
      # Apply the safety mask to every policy's actions (the paper's setting); off for study.
      safety_mask: true
      # K: ground users (sources and destinations) in each UAV's local observation.
      obs_num_users: 10
      # Order of the K users in o_i: 'distance' (nearest first) or 'index' (S_1..S_C, D_1..D_C).
      obs_order: index
      # o_i: 'paper' (own state, K users), 'extended' (+ users' roles, partners, M UAVs) or
      # 'pairs' (every pair, nearest midpoint first, + M UAVs; K and obs_order unused).
      obs_mode: pairs
      # M: other UAVs (nearest first) whose relative positions the 'extended'/'pairs' o_i holds.
      obs_num_uavs: 2
      # 'pairs' o_i only: also one flag per pair slot, 1 where the UAV itself relays the pair.
      obs_relayed: false
      # 'pairs' o_i only: its pair slots nearest midpoint first ('distance') or in pair order
      # ('index': slot n is always pair n, so an actor can tell the pairs apart).
      obs_pair_order: distance
      # R_i of r_i: 'relay' (what UAV i relays; paper) or 'marginal' (team - team without i).
      credit: marginal
      # Inter-UAV distance at which the spacing part of R_coop saturates, in m.
      ideal_spacing_m: 30.0
      # Weight of total throughput (per Mbit/s) in the global reward R_t (initial value).
      w_thr: 1.0
      # Weight of the cooperation bonus R_coop in R_t (initial value).
      w_coop: 0.5
      # Weight of the collision-risk penalty P_col in R_t (initial value, curriculum-driven).
      w_col: 2.0
      # Weight of the flight-energy penalty P_fly in R_t (initial value).
      w_fly: 0.1
      # Weight of the UAV's own relayed throughput (per Mbit/s) in its individual reward r_i.
      alpha_thr: 1.0
      # Weight of the assignment bonus B_assign in r_i.
      alpha_assign: 0.2
      # Weight of the shared collision-risk penalty in r_i.
      alpha_col: 1.0
      # How a step is computed: 'numpy' (the reference), 'numba' (compiled) or 'auto'.
      kernel: numpy
    baselines:
      # Safe-Greedy: UAVs closer than this, in m, push each other away.
      repulsion_radius_m: 20.0
      # Safe-Greedy: strength of the repulsion relative to the unit attraction.
      repulsion_gain: 3.0
      # Spacing-Coop: strength of the tanh spacing term relative to the unit attraction.
      spacing_gain: 1.0
      # Spacing-Coop: distance scale of the tanh, in m.
      spacing_scale_m: 10.0
      # A move must point at least this much (cosine) along the desired direction.
      stay_threshold: 0.3
    curriculum:
      # Run the controller at all (off: the world's initial weights throughout).
      enabled: false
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
    swarm:
      # Wall time the simulator waits for an agent's action of a tick before the fallback.
      action_timeout_s: 1.0
      # Wall time to wait for the graph (and for the first actions) before giving up.
      startup_timeout_s: 60.0
      # A training agent that holds no valid trainer weights this long after its first
      # observation ends the mission, naming why (what it dropped): it cannot fly without them.
      weights_timeout_s: 10.0
      # A tick in which more than this fraction of the actions fell back counts as stalled.
      stall_fraction: 0.5
      # The simulator ends the mission, naming the silent agents, when every tick for this long
      # (wall time, after tick 0) was stalled: a mission that cannot progress fails.
      stall_timeout_s: 30.0
      # In train mode the simulator steps tick t only once the trainer has learned from tick t -
      # trainer_lag_ticks (paid every update owed for it; ``trainer/progress``), so the agents'
      # data keeps pace with the learner and training.update_to_data_ratio holds during the
      # mission, as in uav_train. 0 = never wait: the simulator runs ahead and the trainer pays
      # what it owes after the last tick, on data of ever older weights.
      trainer_lag_ticks: 4
      # Wall time after which the simulator sends a tick's observation again (the same bytes) to
      # an agent whose action has not come, and then again as often until action_timeout_s: a
      # stranger flooding a topic can push a message out of a reader's queue, and the agent
      # answers a repeat with the action it sent for that tick.
      resend_s: 0.25
      # What a missing action becomes: 'hover' = Stay at the power level that UAV used last (the
      # lowest level before its first action). Every fallback is counted in sim/fallbacks.
      fallback: hover
      # Wall time between two Metrics messages of the simulator and of the trainer.
      metrics_period_s: 0.5
      # The trainer publishes new weights to every agent after this many learner updates.
      weights_every_updates: 100
      # History depth of /transition (reliable, keep_last): ticks a slow trainer may lag.
      transition_depth: 1000
      # The trainer node also checkpoints this often (wall time, when it has new data), on top
      # of ``training.checkpoint_every`` env steps: a crashed trainer loses no more work. These
      # replace checkpoints/latest.pt; step_<n>.pt files come at checkpoint_every only.
      checkpoint_period_s: 60.0
      # The mission key (32 random bytes, mode 0600) that tags every message a node acts on
      # (uav_common.auth); run_swarm.sh makes one per mission or takes --key-file. '' =
      # unauthenticated (nodes started by hand; each logs a warning).
      key_file: ''
      # The mission's id, inside every tag: the same on every host of one mission, new for each
      # mission (run_swarm.sh draws one or takes --mission-id).
      mission_id: ''
      # Linux scheduling policy of the threads of the agents, the trainer and the recorder
      # (uav_common.scheduling; the simulator keeps the launcher's): 'inherit' = leave the
      # threads as started (e.g. under chrt); 'batch' = SCHED_BATCH, a node woken by the tick's
      # messages does not preempt the simulator still publishing them (a shorter tick on an
      # otherwise idle machine, the same results); 'normal' = SCHED_OTHER. Both 'batch' and
      # 'normal' replace a policy set from outside.
      scheduling: inherit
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
      advantage_weight: 0.0
      # 'v' = the paper's centralized critic V_phi(s), trained on R_t, feeding lambda A and the
      # replay's priorities; 'none' = no critic update (independent double-DQN actors on their
      # r_i, priorities from their TD errors alone: the ablation of what the critic buys; needs
      # advantage_weight 0).
      critic: v
      # Hidden layer widths of every actor MLP.
      actor_hidden: [64, 64]
      # Hidden layer widths of the critic MLP.
      critic_hidden: [128, 128]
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
      seed: 2
      # Environment steps between two rows of metrics.csv.
      log_every: 5000
      # Environment steps between two greedy evaluations (also done at the end).
      eval_every: 50000
      # Episodes per greedy evaluation (the same seeds every time).
      eval_episodes: 16
      # Seed of the evaluation episodes (shared with the baselines' evaluation).
      eval_seed: 1000
      # Environment steps between two checkpoints (also one at the end).
      checkpoint_every: 400000
      # 'cpu', 'cuda' or 'auto' (cuda when available).
      device: auto
      # uav_train's torch threads (0: torch's default); trainer_node sets its own.
      torch_threads: 1
      # uav_train: 2 runs an update's critic half on a thread beside the actors' (same bits).
      update_threads: 1
