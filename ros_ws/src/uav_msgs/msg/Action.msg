# The actions one UAV chose for one tick, for every world: agent i -> /uav_<i>/action.

# HMAC-SHA256 tag under the mission key (see PolicyWeights.auth_tag). Always first.
uint8[32] auth_tag

# The auth_tag of the Observation this answers, as the agent received it: the simulator
# flies the action only if it is the tag of the observation it sent that agent for the tick
# (all zeros when the mission has no key: then the tick alone is compared). Fixed size, so
# the layout after it does not depend on its value.
uint8[32] observation_tag

# stamp: simulated time of the observation this answers (copied from its header).
std_msgs/Header header
# Tick id of the observation this answers; the simulator drops actions for any other tick.
uint64 tick
# Index i of the UAV that acted, in [0, num_uavs).
uint32 agent_id
# Chosen action per world, shape (num_worlds,), each in [0, num_actions):
# action = move * num_power_levels + power_level (move 0..6: stay, N, S, E, W, up, down).
uint8[] actions
# Version of the policy weights that chose these actions (0: initial / not from a trainer).
uint64 policy_version
# Exploration rate epsilon used for this tick (0 when flying greedily), dimensionless.
float32 epsilon
# Name of what chose the actions: 'ctde' for the learned actor, else a baseline's name.
string policy_name
# Messages this agent has dropped so far, every topic (failed authentication, checks, order).
uint32 dropped_messages
