# One named scalar measurement.

# Namespaced key, e.g. 'team/throughput_mbps', 'agent_3/q_loss', 'losses/critic'.
string key
# Value, in the unit the key's suffix names (_mbps: Mbit/s, _m: metres, else dimensionless).
float64 value
