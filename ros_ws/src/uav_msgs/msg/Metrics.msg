# A batch of scalar metrics from one node at one moment: sim, trainer -> /metrics.

# HMAC-SHA256 tag under the mission key (see PolicyWeights.auth_tag). Always first.
uint8[32] auth_tag

# stamp: simulated time the metrics refer to.
std_msgs/Header header
# Name of the node that measured them, e.g. 'sim_node', 'trainer_node'.
string source
# Tick of the mission the metrics refer to.
uint64 tick
# Environment steps taken so far, summed over all worlds.
uint64 env_steps
# The measurements; each key appears at most once.
Metric[] metrics
