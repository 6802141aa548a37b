# The heuristic baselines of uav-relay-marl (uav_agent.baselines).
# Regenerate from the dataclass defaults: python -m uav_common.default_config baselines.yaml PATH
/**:
  ros__parameters:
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
