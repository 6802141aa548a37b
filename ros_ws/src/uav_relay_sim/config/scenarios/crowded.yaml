# crowded: more pairs than UAVs (8 pairs, 5 UAVs): UAVs must share their band among several
# pairs, and where they place themselves decides which pairs share.
/**:
  ros__parameters:
    world:
      num_pairs: 8
