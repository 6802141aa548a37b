# The weights of one agent's actor: trainer -> /uav_<i>/policy (reliable, transient_local,
# depth 1, so a late or restarted agent receives the current weights at once).
# Never pickled bytes: plain named float32 tensors that any language can read.

# HMAC-SHA256 tag under the mission key over the mission id, the type name and every
# serialized byte of this message but the tag (uav_common.auth); all zeros when the
# mission has no key. Always the first field: its 32 bytes follow the 4-byte CDR
# encapsulation header, and the layout after it does not depend on its value.
uint8[32] auth_tag

# stamp: simulated time at which the trainer published these weights.
std_msgs/Header header
# Index i of the UAV whose actor these weights are, in [0, num_uavs).
uint32 agent_id
# Trainer epoch: fixed for one trainer process (its start time, ns since the Unix epoch), so
# a trainer restarted without its checkpoint still publishes weights an agent accepts.
uint64 epoch
# Version, > 0, strictly increasing per agent within a run (a trainer resumed from its
# checkpoint goes on from it); an agent rejects weights whose (epoch, version) is not newer
# than those it flies.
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
# shape and little-endian float32 bytes, in order (see uav_agent for the exact recipe): an
# integrity check anyone can compute, so not an authentication.
string digest
