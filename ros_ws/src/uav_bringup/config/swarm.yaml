# How a mission runs over the ROS 2 graph (uav_swarm and every node it starts).
# Regenerate from the dataclass defaults: python -m uav_common.default_config swarm.yaml PATH
/**:
  ros__parameters:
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
