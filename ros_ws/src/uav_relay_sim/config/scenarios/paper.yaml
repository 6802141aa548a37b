# paper: the paper's single setting (its Table I): 5 UAVs, 5 ground pairs in a 120 m area,
# two jammers near one corner. Nothing is overridden: these are world.yaml's defaults.
/**:
  ros__parameters:
    world: {}
