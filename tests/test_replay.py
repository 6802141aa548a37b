"""Prioritized replay: the sum tree samples in proportion to priority, IS weights are right."""

import numpy as np
import pytest
from uav_trainer.replay import PrioritizedReplay, SumTree


def test_sum_tree_sums_and_finds():
    """Every node is the sum of its children; find() maps prefix sums to leaves."""
    tree = SumTree(5)
    assert tree.leaves == 8
    tree.assign([0, 1, 2, 3, 4], [1.0, 2.0, 3.0, 4.0, 5.0])
    assert tree.total == 15.0
    np.testing.assert_array_equal(tree.find([0.0, 0.99, 1.0, 2.99, 3.0, 5.99, 6.0, 14.99]),
                                  [0, 0, 1, 1, 2, 2, 3, 4])
    tree.assign([1, 1], [7.0, 0.5])  # a repeated index keeps its last value
    assert tree.get([1])[0] == 0.5 and tree.total == pytest.approx(13.5)
    for node in range(1, tree.leaves):
        assert tree.nodes[node] == pytest.approx(tree.nodes[2 * node] + tree.nodes[2 * node + 1])


def make_buffer(priorities, alpha=1.0):
    """Return a buffer of len(priorities) transitions with those priorities."""
    buffer = PrioritizedReplay(16, {'x': ((), np.int64)}, alpha=alpha, epsilon=1e-9, seed=7)
    buffer.add({'x': np.arange(len(priorities))})
    buffer.update_priorities(np.arange(len(priorities)), np.asarray(priorities) - 1e-9)
    return buffer


def test_samples_in_proportion_to_priority():
    """With alpha = 1 the sampling frequencies match p_i / sum p (fixed seed, 2 % band)."""
    priorities = np.array([1.0, 2.0, 3.0, 4.0, 10.0])
    buffer = make_buffer(priorities)
    counts = np.zeros(len(priorities))
    for _ in range(400):
        sample = buffer.sample(100, beta=0.4)
        np.testing.assert_array_equal(sample.data['x'], sample.indices)
        counts += np.bincount(sample.indices, minlength=len(priorities))
    np.testing.assert_allclose(counts / counts.sum(), priorities / priorities.sum(), atol=0.02)


def test_alpha_flattens_priorities():
    """With alpha = 0, sampling is uniform whatever the TD errors."""
    buffer = make_buffer([1.0, 100.0], alpha=0.0)
    counts = np.bincount(np.concatenate([buffer.sample(100, 1.0).indices
                                         for _ in range(100)]), minlength=2)
    assert abs(counts[0] / counts.sum() - 0.5) < 0.03


def test_importance_weights():
    """w_i = (N P(i))^-beta / max_j w_j over the batch."""
    priorities = np.array([1.0, 3.0])
    buffer = make_buffer(priorities)
    sample = buffer.sample(64, beta=0.5)
    probability = priorities[sample.indices] / priorities.sum()
    expected = (2 * probability) ** -0.5
    np.testing.assert_allclose(sample.weights, expected / expected.max())
    assert set(np.round(sample.weights, 6)) == {1.0, round((1.5 / 0.5) ** -0.5, 6)}


def test_ring_buffer_and_new_transitions_get_max_priority():
    """Oldest slots are overwritten; new ones enter at the highest priority seen."""
    buffer = PrioritizedReplay(4, {'x': ((), np.int64)}, alpha=1.0, epsilon=0.0, seed=0)
    buffer.add({'x': np.arange(3)})
    buffer.update_priorities([0, 1, 2], [0.5, 5.0, 1.0])
    buffer.add({'x': np.array([10, 11])})
    assert len(buffer) == 4 and list(buffer.storage['x']) == [11, 1, 2, 10]
    np.testing.assert_allclose(buffer.tree.get([0, 3]), [5.0, 5.0])


def test_bad_input():
    """Wrong fields or shapes, NaN TD errors, sampling an empty buffer: clear errors."""
    buffer = PrioritizedReplay(4, {'x': ((2,), np.float32)})
    with pytest.raises(ValueError, match='empty'):
        buffer.sample(2, 0.4)
    with pytest.raises(ValueError, match='fields differ'):
        buffer.add({'y': np.zeros((1, 2))})
    with pytest.raises(ValueError, match='shape'):
        buffer.add({'x': np.zeros((1, 3))})
    buffer.add({'x': np.zeros((2, 2))})
    with pytest.raises(ValueError, match='non-finite'):
        buffer.update_priorities([0], [np.nan])


def test_state_round_trip():
    """A restored buffer samples exactly what the original samples next."""
    buffer = make_buffer([1.0, 2.0, 5.0])
    clone = PrioritizedReplay(16, {'x': ((), np.int64)}, alpha=1.0, epsilon=1e-9, seed=99)
    clone.load_state_dict(buffer.state_dict())
    a, b = buffer.sample(32, 0.7), clone.sample(32, 0.7)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.weights, b.weights)
