# contested: the two jammers stand inside the area, 40 m apart across its centre, where most
# pairs' links pass; a UAV that keeps away from them leaves pairs unserved, so avoiding the
# jamming costs coverage (the anti-jamming trade-off the paper describes).
/**:
  ros__parameters:
    world:
      jammer_positions_m: [40.0, 60.0, 1.5, 80.0, 60.0, 1.5]
