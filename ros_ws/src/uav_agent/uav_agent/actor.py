"""
One agent's actor as it flies: a numpy MLP Q-network over its own observation.

An agent node holds only this (no torch: it starts in a fraction of the time and exits
without torch's native teardown), and every in-process evaluation flies the same class
(``uav_trainer.policy_file.GreedyActorPolicy``), so a mission through the ROS graph and an
in-process evaluation choose the same actions bit for bit. The tensors are those the
trainer exports (``StackedQNetwork.agent_tensors``, ``torch.nn.Linear`` layout:
``net.<2k>.weight`` ``(out, in)``, ``net.<2k>.bias`` ``(out,)``, ``obs_norm.mean`` and
``obs_norm.var`` ``(obs_dim,)``), all float32; the forward pass is float32 throughout::

    x = clip((obs - mean) / sqrt(var + 1e-8), +-OBS_CLIP)
    x = relu(x @ W_k.T + b_k)   for every hidden layer, then   Q = x @ W_last.T + b_last

(``W_k.T`` is kept as a C-contiguous array, so an agent and an evaluation multiply the
same memory layout.) The rows go through the layers in blocks small enough that OpenBLAS
multiplies each block on one thread (it threads a product only above m n k = 4 x 65536;
the whole blocks go through each layer as one stacked matmul, one BLAS call per block):
an agent runs one BLAS thread and an evaluation the machine's default, and a threaded
product can round differently (it did at B >= 256 on an AMD EPYC with OpenBLAS 0.3.31), so
blocks keep both on the same bits whatever the thread count.
"""

import numpy as np

OBS_CLIP = 10.0
VAR_EPSILON = np.float32(1e-8)
# OpenBLAS runs a GEMM on one thread when m * n * k <= SMP_THRESHOLD_MIN (65536) *
# GEMM_MULTITHREAD_THRESHOLD (4, its default): interface/gemm.c.
SINGLE_THREAD_MNK = 65536 * 4


def layer_sizes(in_dim, hidden, out_dim):
    """Return the (in, out) sizes of the MLP's layers."""
    dims = [in_dim, *hidden, out_dim]
    return list(zip(dims[:-1], dims[1:]))


def architecture_name(hidden):
    """Return the architecture tag of an MLP, e.g. ``'mlp:128-128'`` (in PolicyWeights)."""
    return 'mlp:' + '-'.join(str(h) for h in hidden)


def masked_argmax(q_values, mask):
    """Greedy action among the allowed ones: the first maximum of Q where ``mask``."""
    return np.where(mask, q_values, -np.inf).argmax(axis=-1)


class Actor:
    """One agent's MLP Q-network, float32 numpy; starts with zero weights, unit variance."""

    def __init__(self, obs_dim, num_actions, hidden=(128, 128)):
        """Create the MLP ``obs -> Q(obs, .)`` of these sizes."""
        self.obs_dim, self.num_actions, self.hidden = obs_dim, num_actions, tuple(hidden)
        self.layers = [(np.zeros((fan_in, fan_out), np.float32), np.zeros(fan_out, np.float32))
                       for fan_in, fan_out in layer_sizes(obs_dim, hidden, num_actions)]
        self.obs_mean = np.zeros(obs_dim, np.float32)
        self.obs_scale = np.sqrt(np.ones(obs_dim, np.float32) + VAR_EPSILON)

    @property
    def architecture(self):
        """Return the architecture tag, e.g. ``'mlp:128-128'``."""
        return architecture_name(self.hidden)

    def expected_shapes(self):
        """Return ``{name: shape}`` of the tensors ``load_tensors`` accepts, in order."""
        shapes = {}
        for index, (fan_in, fan_out) in enumerate(
                layer_sizes(self.obs_dim, self.hidden, self.num_actions)):
            shapes[f'net.{2 * index}.weight'] = (fan_out, fan_in)
            shapes[f'net.{2 * index}.bias'] = (fan_out,)
        shapes['obs_norm.mean'] = (self.obs_dim,)
        shapes['obs_norm.var'] = (self.obs_dim,)
        return shapes

    def load_tensors(self, tensors):
        """
        Load an exported slice: ``{name: array}`` as ``expected_shapes`` names them.

        :raises ValueError: if a name is missing or extra, a shape differs, or a value is
            not finite; nothing is loaded then.
        """
        expected = self.expected_shapes()
        if set(tensors) != set(expected):
            missing = sorted(set(expected) - set(tensors))
            extra = sorted(set(tensors) - set(expected))
            raise ValueError(f'actor tensors do not match: missing {missing}, extra {extra}')
        arrays = {}
        for name, shape in expected.items():
            value = np.asarray(tensors[name])
            if value.shape != shape:
                raise ValueError(f'tensor {name} has shape {value.shape}, expected {shape}')
            value = value.astype(np.float32)  # a copy: later changes to the source stay out
            if not np.isfinite(value).all():
                raise ValueError(f'tensor {name} has non-finite values')
            arrays[name] = value
        if (arrays['obs_norm.var'] < 0).any():
            raise ValueError('tensor obs_norm.var has negative values')
        # Kept as (in, out), C-contiguous: x @ W runs ~1.4x faster than x @ W.T of a view.
        self.layers = [(np.ascontiguousarray(arrays[f'net.{2 * k}.weight'].T),
                        arrays[f'net.{2 * k}.bias']) for k in range(len(self.layers))]
        self.obs_mean = arrays['obs_norm.mean']
        self.obs_scale = np.sqrt(arrays['obs_norm.var'] + VAR_EPSILON)

    def q_values(self, observations):
        """Q-values ``(B, num_actions)`` float32 for raw observations ``(B, obs_dim)``."""
        x = np.asarray(observations, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.obs_dim:
            raise ValueError(f'observations of shape {x.shape}, expected (B, {self.obs_dim})')
        x = np.clip((x - self.obs_mean) / self.obs_scale, -OBS_CLIP, OBS_CLIP)
        rows = self._block_rows
        whole = len(x) // rows * rows
        if len(x) <= rows:
            return self._forward(x)
        parts = []
        if whole:
            # The whole blocks as one stack (blocks, rows, in): numpy's matmul multiplies
            # each block by its own BLAS call, the same call as for a block alone, without
            # a Python loop over the blocks (greedy 1.55x at B = 256:
            # docs/runs/bench/actor/stacked_blocks.log).
            parts.append(self._forward(x[:whole].reshape(-1, rows, self.obs_dim))
                         .reshape(whole, self.num_actions))
        if whole < len(x):
            parts.append(self._forward(x[whole:]))
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    @property
    def _block_rows(self):
        """Rows per block: every layer's product of a block stays on one BLAS thread."""
        widest = max(weight.shape[0] * weight.shape[1] for weight, _ in self.layers)
        rows = max(1, SINGLE_THREAD_MNK // widest)
        # Rounded down to a power of two, so that every block but the last is whole row
        # tiles of OpenBLAS's kernels (4, 8 or 16 rows).
        return 1 << (rows.bit_length() - 1)

    def _forward(self, x):
        """Return the MLP's output for normalised rows: one block, or a stack of blocks."""
        last = len(self.layers) - 1
        for index, (weight, bias) in enumerate(self.layers):
            x = x @ weight
            x += bias
            if index < last:
                np.maximum(x, 0.0, out=x)
        return x

    def greedy(self, observations, action_mask):
        """Return the ``(B,)`` greedy allowed actions (int64); the agent node calls this."""
        return masked_argmax(self.q_values(observations), np.asarray(action_mask, bool))

    def explore(self, observations, action_mask, epsilon, rng):
        """
        Epsilon-greedy over the allowed actions only; a masked action is never chosen.

        :param epsilon: probability of a uniformly random allowed action, per world.
        :param rng: numpy Generator for the exploration draws.
        :return: ``(B,)`` int64 actions.
        """
        mask = np.asarray(action_mask, bool)
        greedy = self.greedy(observations, mask)
        if epsilon <= 0:
            return greedy
        random_allowed = np.where(mask, rng.random(mask.shape), -1.0).argmax(axis=-1)
        return np.where(rng.random(greedy.shape) < epsilon, random_allowed, greedy)
