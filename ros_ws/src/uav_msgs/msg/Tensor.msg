# One named float32 tensor, stored flat in row-major (C) order.

# Parameter name, e.g. 'net.0.weight' or 'obs_norm.mean'.
string name
# Shape of the tensor; the product of its entries equals len(data) (empty shape: a scalar).
uint32[] shape
# Values, row-major, float32.
float32[] data
