# The global state of every world at one tick: sim -> /world_state (trainer, recorder only).
# CTDE actors never subscribe to it: global information is for centralized training. Only
# agents flying a heuristic baseline (which reads global positions by definition) do.
# Arrays are flattened row-major; their lengths must equal the products stated below.
# Positions and resources are float64, the world's own precision, so a heuristic flown from
# this message acts exactly as it does in-process.

# HMAC-SHA256 tag under the mission key (see PolicyWeights.auth_tag). Always first.
uint8[32] auth_tag

# stamp: simulated time of the tick; frame_id: frame of all positions (ENU, metres).
std_msgs/Header header
# Tick counter of the mission, the same id as the observations of this tick.
uint64 tick
# Number of worlds B, UAVs N_U, ground user pairs N_C and jammers J.
uint32 num_worlds
uint32 num_uavs
uint32 num_pairs
uint32 num_jammers
# Episode step of each world, shape (num_worlds,), in steps since that world's reset.
uint32[] episode_step
# UAV positions (x, y, z), shape (num_worlds, num_uavs, 3), in m.
float64[] uav_positions
# Remaining UAV battery energy, shape (num_worlds, num_uavs), in J.
float64[] uav_energy
# Stationary time tau_stay of each UAV, shape (num_worlds, num_uavs), in steps.
float64[] uav_tau_stay
# Transmit power each UAV used in the last step, shape (num_worlds, num_uavs), in W.
float64[] uav_tx_power
# Source user positions S_n, shape (num_worlds, num_pairs, 3), in m.
float64[] source_positions
# Destination user positions D_n, shape (num_worlds, num_pairs, 3), in m.
float64[] destination_positions
# Jammer positions, one per jammer (static), in m.
geometry_msgs/Point[] jammer_positions
# Jammer transmit power, one per jammer, in W.
float32[] jammer_power
