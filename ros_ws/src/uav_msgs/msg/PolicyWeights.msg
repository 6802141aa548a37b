# The weights of one agent's actor: trainer -> /uav_<i>/policy (reliable, transient_local,
# depth 1, so a late or restarted agent receives the current weights at once).
# Never pickled bytes: plain named float32 tensors that any language can read.

# stamp: simulated time at which the trainer published these weights.
std_msgs/Header header
# Index i of the UAV whose actor these weights are, in [0, num_uavs).
uint32 agent_id
# Monotonic version, > 0, strictly increasing per agent; an agent rejects a version not
# newer than the one it flies.
uint64 version
# Network family and layout the tensors belong to, e.g. 'mlp:64-64' (see uav_agent).
string architecture
# Observation length the network expects and number of actions it scores.
uint32 obs_dim
uint32 num_actions
# The tensors: network parameters and the observation normalisation statistics.
Tensor[] tensors
# Name of the digest algorithm, 'sha256'.
string digest_algorithm
# Lowercase hex digest over agent_id, version, architecture and every tensor's name,
# shape and little-endian float32 bytes, in order (see uav_agent for the exact recipe).
string digest
