"""
Bring-up of uav-relay-marl: what starts and composes the other packages.

The swarm launcher (``uav_swarm``, behind ``run_swarm.sh``), the monitor node, the mission
plots, ``uav_evaluate`` and the planner reference.

The top of the stack: it composes the simulator, the agents and the trainer; nothing else
imports it.
"""
