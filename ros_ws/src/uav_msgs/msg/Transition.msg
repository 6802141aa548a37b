# One environment step of every world, everything the centralized learner needs:
# (s, {o_i}, {a_i}, R, {r_i}, s', {o'_i}, terminated, truncated). sim -> /transition.
# Arrays are flattened row-major; their lengths must equal the products stated below.
# Flags (masks, terminated, truncated) are uint8 0/1, not bool (see Observation.msg).

# HMAC-SHA256 tag under the mission key (see PolicyWeights.auth_tag). Always first.
uint8[32] auth_tag

# stamp: simulated time at which s' was observed.
std_msgs/Header header
# Tick id of s (the observations the actions answered); s' belongs to tick + 1.
uint64 tick
# Number of worlds B, of agents N, and the sizes of one state, observation and mask.
uint32 num_worlds
uint32 num_agents
uint32 state_dim
uint32 obs_dim
uint32 num_actions
# Global state s_t, shape (num_worlds, state_dim), un-normalised world units.
float32[] state
# Local observations o_{i,t}, shape (num_worlds, num_agents, obs_dim).
float32[] observations
# Actions a_{i,t} applied after the safety mask, shape (num_worlds, num_agents).
uint8[] actions
# Global reward R_t, shape (num_worlds,), dimensionless (weighted sum, see the world model).
float32[] global_reward
# Individual rewards r_{i,t}, shape (num_worlds, num_agents), dimensionless.
float32[] individual_rewards
# The unweighted terms of R_t, shape (num_worlds, 4): total throughput (Mbit/s), R_coop,
# P_col, P_fly (uav_common.reward_terms.GLOBAL_TERMS). The learner weights them when it samples,
# so a change of the curriculum's weights never leaves stale rewards in its replay.
float32[] global_terms
# The unweighted terms of r_{i,t}, shape (num_worlds, num_agents, 3): R_i (Mbit/s, relayed
# or marginal as world.credit says), B_assign(i), P_col (reward_terms.INDIVIDUAL_TERMS).
float32[] individual_terms
# Next global state s_{t+1}, shape (num_worlds, state_dim). For a world whose episode ended
# this is the final state of that episode, not the first state of the next one.
float32[] next_state
# Next local observations o_{i,t+1}, shape (num_worlds, num_agents, obs_dim), same rule.
float32[] next_observations
# Safety mask at s_{t+1}, shape (num_worlds, num_agents, num_actions): 1 where allowed.
uint8[] next_action_mask
# Per world, 1 if the episode ended in a terminal state (no bootstrapping from s_{t+1}).
uint8[] terminated
# Per world, 1 if the episode was cut by the time limit (bootstrapping from s_{t+1} is valid).
uint8[] truncated
# Policy version each agent used for its actions, shape (num_agents,).
uint64[] policy_versions
