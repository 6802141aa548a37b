"""``uav_bench swarm``: the swarm through the graph against in-process, part by part."""
