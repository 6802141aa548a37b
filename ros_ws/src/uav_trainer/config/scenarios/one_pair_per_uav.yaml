# one_pair_per_uav's own training values, laid over the released recipe (world.yaml,
# train.yaml, ctde_release.yaml) by uav_train_scenario; the evidence is in docs/ablations.md
# ("One pair per UAV: a division of the pairs"), runs in docs/runs/scenarios/one_pair_per_uav.
/**:
  ros__parameters:
    world:
      # The pairs in o_i in pair order (slot n is pair n), not nearest first: a UAV can tell
      # which pair is which, so it can keep to one.
      obs_pair_order: index
    learner:
      # The fixed_pair heuristic (UAV i to pair i mod C) as a large-margin teacher term on the
      # actors (in process only): the division of the pairs the actors do not find alone.
      teacher: fixed_pair
      # Held at 0.1 after the first half: at 0 the division fell apart (0.76 Mbit/s).
      teacher_weight_end: 0.1
    curriculum:
      # Off: with the teacher the swarm stayed below the measured set point, the controller
      # raised w_thr to its bound (4x) in the last 20 % and the critic could not follow
      # (V(s_0)/MC 0.40); without it 0.94-0.95 and the same division.
      enabled: false
