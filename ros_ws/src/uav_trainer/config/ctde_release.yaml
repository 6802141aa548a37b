# The released CTDE configuration (models/ctde_default.pt): an overlay on world.yaml and
# train.yaml. Each value differs from the defaults for the reason given; the evidence is in
# the README's ablation table (docs/runs/ablations) and ../shared/docs/TRIALS.md.
#   uav_train --config ros_ws/src/uav_relay_sim/config/world.yaml \
#             --config ros_ws/src/uav_trainer/config/train.yaml \
#             --config ros_ws/src/uav_trainer/config/ctde_release.yaml --set training.seed=0
/**:
  ros__parameters:
    world:
      # Every ground user in o_i, in pair order (S_1..S_5, D_1..D_5): a UAV sees all pairs.
      obs_num_users: 10
      obs_order: index
      # Plus each user's role and partner and the 2 nearest UAVs: the shared P_col of r_i
      # becomes observable (ablation at 250k steps: collision penalty 0.24 -> 0.14).
      obs_mode: extended
      obs_num_uavs: 2
      # r_i credits a UAV with what the team would lose without it, not with the pairs it
      # happens to relay: taking another UAV's pair no longer pays (P_col 0.14 -> 0.05).
      credit: marginal
    learner:
      # lambda = 0: the lambda A term slowed learning in this world (TRIALS.md).
      advantage_weight: 0.0
      # Smaller MLPs: half the update time on 2 cores; the observation is 91 numbers.
      actor_hidden: [64, 64]
      critic_hidden: [128, 128]
    training:
      # Checkpoints hold the 200k-transition replay (~0.8 GB each): fewer of them.
      checkpoint_every: 300000
