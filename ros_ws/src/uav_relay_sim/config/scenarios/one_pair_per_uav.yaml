# one_pair_per_uav: each UAV relays at most one pair (max_pairs_per_uav: 1), so the five UAVs
# cover the five pairs only if they spread over them: coordination decides coverage.
/**:
  ros__parameters:
    world:
      max_pairs_per_uav: 1
