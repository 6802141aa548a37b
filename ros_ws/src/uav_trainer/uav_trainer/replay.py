"""
Prioritized experience replay (Schaul et al.) with a vectorised numpy sum tree.

Sampling, priority updates and insertion are whole-array operations level by level up and
down the tree, never a Python loop per sample. Sampling is stratified: the total priority
is cut into ``batch`` equal segments and one point is drawn in each. P(i) = p_i^alpha /
sum_k p_k^alpha; importance-sampling weights w_i = (size * P(i))^-beta, divided by the
largest weight of the batch. New transitions enter with the largest priority seen so far.
"""

from typing import NamedTuple

import numpy as np


class SumTree:
    """A complete binary tree over ``capacity`` leaves; each node holds its subtree's sum."""

    def __init__(self, capacity):
        """Create a tree with room for ``capacity`` leaves (rounded up to a power of 2)."""
        self.leaves = 1 << max(0, int(capacity - 1).bit_length())
        self.capacity = capacity
        self.nodes = np.zeros(2 * self.leaves)  # node k has children 2k and 2k+1; root 1

    @property
    def total(self):
        """Sum of all leaf values."""
        return float(self.nodes[1])

    def assign(self, indices, values):
        """Set leaves ``indices`` to ``values`` and refresh their ancestors (vectorised)."""
        indices = np.asarray(indices, dtype=np.int64)
        node = indices + self.leaves
        self.nodes[node] = values  # a repeated index keeps its last value, as numpy assigns
        if not node.size:
            return
        # Level by level up to the root. A parent met twice is written twice with the same
        # sum (its children are final by then), which costs less than deduplicating it.
        nodes = self.nodes
        for _ in range(self.leaves.bit_length() - 1):
            node = node >> 1
            nodes[node] = nodes[2 * node] + nodes[2 * node + 1]

    def get(self, indices):
        """Return the values of leaves ``indices``."""
        return self.nodes[np.asarray(indices, dtype=np.int64) + self.leaves]

    def find(self, points):
        """
        Return, for each point in ``[0, total)``, the leaf whose prefix-sum range holds it.

        :param points: ``(batch,)`` floats.
        :return: ``(batch,)`` int64 leaf indices.
        """
        points = np.array(points, dtype=np.float64)
        node = np.ones(points.shape, dtype=np.int64)
        nodes = self.nodes
        for _ in range(self.leaves.bit_length() - 1):
            node <<= 1  # the left child
            left = nodes[node]
            right = points >= left
            # Never step into an empty right subtree through rounding at the very end.
            right &= nodes[node + 1] > 0
            np.subtract(points, left, out=points, where=right)
            node += right
        return node - self.leaves


class ReplaySample(NamedTuple):
    """A prioritized minibatch: the stored fields, their slots and IS weights."""

    indices: np.ndarray
    """``(batch,)`` buffer slots, for ``update_priorities``."""
    weights: np.ndarray
    """``(batch,)`` importance-sampling weights in (0, 1]."""
    data: dict
    """Field name -> ``(batch, ...)`` array."""


class PrioritizedReplay:
    """A ring buffer of transitions with proportional prioritized sampling."""

    def __init__(self, capacity, fields, alpha=0.6, epsilon=1e-3, seed=0):
        """
        Allocate the buffer.

        :param capacity: number of transitions kept (oldest overwritten first).
        :param fields: ``{name: (shape, dtype)}`` of one transition.
        :param alpha: priority exponent (0: uniform sampling).
        :param epsilon: added to every |TD error| so no transition has zero priority.
        :param seed: seed of the sampling generator.
        """
        if capacity < 1:
            raise ValueError(f'replay capacity must be >= 1, got {capacity}')
        self.capacity, self.alpha, self.epsilon = capacity, alpha, epsilon
        self.tree = SumTree(capacity)
        self.storage = {name: np.zeros((capacity, *shape), dtype=dtype)
                        for name, (shape, dtype) in fields.items()}
        self.size = 0
        self.cursor = 0
        self.max_priority = 1.0
        self.rng = np.random.default_rng(seed)

    def __len__(self):
        """Return the number of transitions stored."""
        return self.size

    def add(self, batch):
        """
        Store a batch of transitions (a dict of ``(n, ...)`` arrays, every field).

        :raises ValueError: if a field is missing, extra, or of the wrong shape.
        """
        if set(batch) != set(self.storage):
            raise ValueError(f'replay fields differ: expected {sorted(self.storage)}, '
                             f'got {sorted(batch)}')
        count = len(next(iter(batch.values())))
        for name, value in batch.items():
            want = (count, *self.storage[name].shape[1:])
            if np.shape(value) != want:
                raise ValueError(f'replay field {name}: shape {np.shape(value)}, expected {want}')
        if count > self.capacity:
            batch = {k: v[-self.capacity:] for k, v in batch.items()}
            count = self.capacity
        slots = (self.cursor + np.arange(count)) % self.capacity
        for name, value in batch.items():
            self.storage[name][slots] = value
        self.tree.assign(slots, self.max_priority ** self.alpha)
        self.cursor = int((self.cursor + count) % self.capacity)
        self.size = min(self.size + count, self.capacity)

    def sample(self, batch_size, beta):
        """
        Draw a prioritized minibatch.

        :param batch_size: number of transitions.
        :param beta: importance-sampling exponent (annealed toward 1 by the caller).
        :return: a ReplaySample.
        """
        if self.size == 0:
            raise ValueError('cannot sample from an empty replay buffer')
        total = self.tree.total
        points = (np.arange(batch_size) + self.rng.random(batch_size)) * (total / batch_size)
        indices = np.minimum(self.tree.find(points), self.size - 1)
        probabilities = self.tree.get(indices) / total
        weights = (self.size * probabilities) ** -beta
        weights /= weights.max()
        data = {name: value[indices] for name, value in self.storage.items()}
        return ReplaySample(indices, weights, data)

    def update_priorities(self, indices, td_errors):
        """Set the priorities of sampled slots from their TD errors: (|delta| + eps)^alpha."""
        td_errors = np.abs(np.asarray(td_errors, dtype=np.float64))
        if not np.isfinite(td_errors).all():
            raise ValueError('replay: non-finite TD errors')
        priorities = td_errors + self.epsilon
        self.max_priority = max(self.max_priority, float(priorities.max()))
        self.tree.assign(indices, priorities ** self.alpha)

    def state_dict(self):
        """Return the buffer as plain values and arrays (for exact resumption)."""
        return {'storage': {k: v[:self.size] for k, v in self.storage.items()},
                'priorities': self.tree.get(np.arange(self.size)), 'size': self.size,
                'cursor': self.cursor, 'max_priority': self.max_priority,
                'rng': self.rng.bit_generator.state}

    def load_state_dict(self, state):
        """Restore what ``state_dict`` returned."""
        size = int(state['size'])
        for name, value in state['storage'].items():
            self.storage[name][:size] = value
        self.tree = SumTree(self.capacity)
        self.tree.assign(np.arange(size), state['priorities'])
        self.size, self.cursor = size, int(state['cursor'])
        self.max_priority = float(state['max_priority'])
        self.rng.bit_generator.state = state['rng']
