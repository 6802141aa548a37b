"""
The radio channel of the paper (Section II-B) as pure functions on numpy arrays.

Deterministic path loss G = max(d, d_min)^-alpha, SINR with thermal noise, co-channel and
jamming interference, Shannon rates and the two-hop relay rate min(UL, DL). Every function
broadcasts over leading batch axes, so one call serves all worlds, pairs and UAVs at once.
Units: positions in m, powers in W, bandwidth in Hz, rates in bit/s.
"""

import numpy as np


def distance(a, b):
    """
    Euclidean distance between points, broadcasting over leading axes.

    :param a: positions ``(..., 3)`` in m.
    :param b: positions ``(..., 3)`` in m, broadcastable against ``a``.
    :return: distances ``(...)`` in m.
    """
    return np.sqrt(squared_norm(a - b))


def squared_norm(v):
    """Squared length of 3-vectors ``(..., 3)``; explicit sums beat a reduce over 3 items."""
    return v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2]


def channel_gain(a, b, alpha, min_distance=1.0):
    """
    Path-loss channel gain G_ab = ||a - b||^-alpha, the distance floored at min_distance.

    :param a: transmitter positions ``(..., 3)`` in m.
    :param b: receiver positions ``(..., 3)`` in m.
    :param alpha: path-loss exponent (the paper: 2.0).
    :param min_distance: distance floor in m, so co-located nodes get a finite gain.
    :return: linear power gains ``(...)``, dimensionless.
    """
    return np.maximum(squared_norm(a - b), min_distance ** 2) ** (-alpha / 2.0)


def jamming_interference(receivers, jammers, jammer_power, alpha, min_distance=1.0):
    """
    I_jam(y) = sum_j P_jam G_jy: the jamming power received at each receiver.

    :param receivers: positions ``(..., 3)`` in m.
    :param jammers: jammer positions ``(J, 3)`` in m.
    :param jammer_power: power of each jammer, scalar or ``(J,)``, in W.
    :return: received jamming power ``(...)`` in W (0 when there are no jammers).
    """
    jammers = np.asarray(jammers, dtype=float).reshape(-1, 3)
    gains = channel_gain(receivers[..., None, :], jammers, alpha, min_distance)
    return np.sum(np.broadcast_to(jammer_power, gains.shape[-1:]) * gains, axis=-1)


def sinr(signal_power, interference_power, noise_power):
    """
    SINR gamma = P_x G_xy / (sigma^2 + I_co + I_jam), with the received signal power given.

    :param signal_power: received signal power P_x G_xy, in W.
    :param interference_power: I_co + I_jam at the receiver, in W.
    :param noise_power: thermal noise sigma^2, in W (> 0).
    :return: the SINR, linear (not dB).
    """
    return signal_power / (noise_power + interference_power)


def shannon_rate(bandwidth, sinr_linear):
    """
    Shannon-Hartley rate R = W log2(1 + gamma).

    :param bandwidth: bandwidth W in Hz (scalar or array, e.g. a UAV's share of the band).
    :param sinr_linear: the SINR, linear.
    :return: the rate in bit/s.
    """
    return bandwidth * np.log2(1.0 + sinr_linear)


def two_hop_rate(uplink_rate, downlink_rate):
    """Decode-and-forward relay: the pair's rate is its bottleneck hop, min(UL, DL)."""
    return np.minimum(uplink_rate, downlink_rate)


def to_db(linear):
    """Power ratio in dB, 10 log10(x)."""
    return 10.0 * np.log10(linear)
