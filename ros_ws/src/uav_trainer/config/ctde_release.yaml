# The released CTDE configuration (models/ctde_default.pt): an overlay on world.yaml and
# train.yaml. Each value differs from the defaults for the reason given; the evidence is in
# docs/ablations.md (runs in docs/runs/ablations).
#   uav_train --config ros_ws/src/uav_relay_sim/config/world.yaml \
#             --config ros_ws/src/uav_trainer/config/train.yaml \
#             --config ros_ws/src/uav_trainer/config/ctde_release.yaml --set training.seed=0
/**:
  ros__parameters:
    world:
      # Every ground pair in o_i, the nearest midpoint first (offsets to its midpoint, S_n and
      # D_n, both gains), then the 2 nearest UAVs: the extended o_i (all users in pair order)
      # held the same information, but an actor could not even imitate safe_greedy from it
      # (0.29 of its actions, against 0.73 from this layout: uav_results imitation), and
      # three seeds at the full budget learned far more with it (README, Training).
      obs_mode: pairs
      obs_num_uavs: 2
      # Unused by the pairs o_i; kept as the released runs were trained with them (so that
      # their checkpoints resume with this overlay): the extended o_i's 10 users, pair order.
      obs_num_users: 10
      obs_order: index
      # r_i credits a UAV with what the team would lose without it, not with the pairs it
      # happens to relay: taking another UAV's pair no longer pays (P_col 0.14 -> 0.05).
      credit: marginal
      # The numpy reference, as the released model was trained: with it and for-each Adam
      # (below) this overlay retrains models/ctde_default.pt bit for bit. 'auto' (the
      # compiled step, rewards equal to numpy's to 1e-12: 195 against 1,130 us a step at
      # B = 16) and fused_adam: true save about a tenth of a run, but the float order then
      # differs and one seed of that path ended lower on the held-out episodes (2.005
      # Mbit/s against 2.048-2.066 for this path's three: docs/runs/release_fast); until
      # more seeds say otherwise the recipe stays on this path.
      kernel: numpy
    learner:
      # lambda = 0: the lambda A term slowed learning in this world (docs/runs/ablations).
      advantage_weight: 0.0
      # Smaller MLPs: half the update time on 2 cores; the observation is 71 numbers.
      actor_hidden: [64, 64]
      critic_hidden: [128, 128]
      # for-each Adam (fused: the same update, equal to rounding only, in a third of the
      # time, 0.26 against 0.68 ms a step of both optimizers; see kernel above).
      fused_adam: false
    training:
      # Checkpoints hold the 200k-transition replay (~0.8 GB each): fewer of them.
      checkpoint_every: 400000
