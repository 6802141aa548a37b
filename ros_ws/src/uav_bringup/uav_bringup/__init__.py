"""
Bring-up of uav-relay-marl: what starts and composes the other packages.

The swarm launcher (``uav_swarm``, behind ``run_swarm.sh``), the monitor node, the mission
plots and ``uav_evaluate``.

The top of the stack: it composes the simulator, the agents, the trainer and the recorder;
nothing else imports it.
"""
