# What one UAV sees at one tick, for every world of the batch: sim -> /uav_<i>/observation.
# Only agent i subscribes to this topic; it is the agent's whole view of the world (CTDE).
# Arrays are flattened row-major; their lengths must equal the products stated below.
# Flags are uint8 0/1, not bool: a bool[] crosses rclpy as a Python list, element by element.

# HMAC-SHA256 tag under the mission key (see PolicyWeights.auth_tag). Always first.
uint8[32] auth_tag

# stamp: simulated time of the tick (the sim node's /clock); frame_id: frame of positions.
std_msgs/Header header
# Tick counter of the mission, starting at 0; the agent answers with the same tick.
uint64 tick
# Index i of the UAV this observation belongs to, in [0, num_uavs).
uint32 agent_id
# Number of independent worlds B stepped together in this tick (B >= 1).
uint32 num_worlds
# Length of one local observation vector o_i (see uav_relay_sim for its layout).
uint32 obs_dim
# Number of discrete actions per UAV (7 moves x 3 power levels = 21 in the paper).
uint32 num_actions
# Local observations o_i, shape (num_worlds, obs_dim), float32, units as documented by the
# world model (positions in m, energy in J, tau_stay in steps, channel gains linear).
float32[] observation
# Safety mask, shape (num_worlds, num_actions): 1 where the action is allowed, else 0.
uint8[] action_mask
# Per world, 1 when this is the first tick of a new episode (the world was just reset).
uint8[] episode_start
