# large: 10 UAVs and 10 pairs over a 200 m area (jammers where the paper has them): the same
# system at twice N, to show it scales in the number of agents.
/**:
  ros__parameters:
    world:
      num_uavs: 10
      num_pairs: 10
      area_size_m: 200.0
