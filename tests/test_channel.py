"""The channel model against values computed by hand."""

import numpy as np
import pytest
from uav_relay_sim import channel


@pytest.mark.parametrize('a, b, alpha, min_distance, expected', [
    ((0, 0, 0), (3, 4, 0), 2.0, 1.0, 1 / 25),          # 3-4-5 triangle
    ((0, 0, 0), (3, 4, 0), 3.0, 1.0, 1 / 125),
    ((1, 2, 3), (1, 2, 13), 2.0, 1.0, 1 / 100),        # 10 m straight up
    ((0, 0, 0), (0, 0, 0.5), 2.0, 1.0, 1.0),           # floored at 1 m
    ((0, 0, 0), (0, 0, 0.5), 2.0, 0.25, 4.0),          # 0.5 m above the floor
])
def test_channel_gain(a, b, alpha, min_distance, expected):
    """G = max(d, d_min)^-alpha."""
    gain = channel.channel_gain(np.array(a, float), np.array(b, float), alpha, min_distance)
    assert gain == pytest.approx(expected, rel=1e-12)


def test_channel_gain_broadcasts_over_batches():
    """One call gives every transmitter-receiver combination."""
    tx = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 10.0]])[:, None]
    rx = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 5.0], [0.0, 0.0, 20.0]])[None]
    gains = channel.channel_gain(tx, rx, 2.0)
    assert gains.shape == (2, 3)
    np.testing.assert_allclose(gains, [[1 / 4, 1 / 25, 1 / 400], [1 / 64, 1 / 25, 1 / 100]])


@pytest.mark.parametrize('receiver, jammers, power, expected', [
    ((0, 0, 10), [(0, 0, 0)], 0.5, 0.5 / 100),
    ((0, 0, 10), [(0, 0, 0), (0, 0, 20)], 0.5, 2 * 0.5 / 100),
    ((3, 4, 0), [(0, 0, 0), (6, 8, 0)], 1.0, 2 / 25),
    ((3, 4, 0), np.zeros((0, 3)), 0.5, 0.0),            # no jammers, no jamming
])
def test_jamming_interference(receiver, jammers, power, expected):
    """I_jam(y) = sum_j P_jam G_jy."""
    value = channel.jamming_interference(np.array(receiver, float), jammers, power, 2.0)
    assert value == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize('signal, interference, noise, expected', [
    (1e-3, 0.0, 1e-3, 1.0),
    (1e-3, 1e-3, 1e-3, 0.5),
    (4e-3, 3e-3, 1e-3, 1.0),
    (0.0, 1.0, 1.0, 0.0),
])
def test_sinr(signal, interference, noise, expected):
    """SINR gamma = S / (sigma^2 + I)."""
    assert channel.sinr(signal, interference, noise) == pytest.approx(expected)


@pytest.mark.parametrize('bandwidth, sinr, expected', [
    (1e6, 0.0, 0.0), (1e6, 1.0, 1e6), (1e6, 3.0, 2e6), (1.23e6, 7.0, 3 * 1.23e6),
    (0.5e6, 15.0, 2e6),
])
def test_shannon_rate(bandwidth, sinr, expected):
    """R = W log2(1 + gamma)."""
    assert channel.shannon_rate(bandwidth, sinr) == pytest.approx(expected)


def test_two_hop_rate_is_the_bottleneck():
    """Decode-and-forward: min(UL, DL), element by element."""
    up, down = np.array([1.0, 5.0, 2.0]), np.array([3.0, 4.0, 2.0])
    np.testing.assert_array_equal(channel.two_hop_rate(up, down), [1.0, 4.0, 2.0])


def test_to_db():
    """10 log10."""
    np.testing.assert_allclose(channel.to_db(np.array([1.0, 10.0, 1e-3])), [0, 10, -30])
    assert channel.to_db(100.0) == pytest.approx(20.0)
