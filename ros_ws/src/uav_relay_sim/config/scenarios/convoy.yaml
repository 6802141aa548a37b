# convoy: each pair is one vehicle group: the destination D_n rides 30 m from its source S_n
# (a heading drawn per episode) instead of wandering on its own, so a pair's two ends stay
# near each other and move together; a relay can follow a pair.
/**:
  ros__parameters:
    world:
      user_mobility: convoy
      convoy_spacing_m: 30.0
