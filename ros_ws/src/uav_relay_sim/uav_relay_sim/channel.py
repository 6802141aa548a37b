"""
The radio channel of the paper (Section II-B) as pure functions on numpy arrays.

Deterministic path loss G = max(d, d_min)^-alpha, SINR with thermal noise, co-channel and
jamming interference, Shannon rates and the two-hop relay rate min(UL, DL). Every function
broadcasts over batch axes, so one call serves all worlds, pairs and UAVs at once; position
arrays hold their (x, y, z) on ``axis`` (the last by default, the first in the world's
batch-last layout). Units: positions in m, powers in W, bandwidth in Hz, rates in bit/s.
"""

import numpy as np


def squared_norm(v, axis=-1):
    """
    Squared length of 3-vectors (explicit sums: faster than a reduce over 3 items).

    :param v: vectors with their 3 components on ``axis``.
    :return: the squared lengths, ``v``'s shape without ``axis``.
    """
    x, y, z = _components(np.asarray(v), axis)
    if np.ndim(x) == 0:  # a single vector
        return x * x + y * y + z * z
    total = x * x
    square = y * y  # one scratch array for the y and z squares: less memory traffic
    total += square
    total += np.multiply(z, z, out=square)
    return total


def _components(v, axis):
    """Return the x, y, z views of ``v`` along ``axis`` (no copy)."""
    if axis == 0:
        return v[0], v[1], v[2]
    if axis in (-1, v.ndim - 1):
        return v[..., 0], v[..., 1], v[..., 2]
    return tuple(np.moveaxis(v, axis, 0))


def distance(a, b, axis=-1):
    """
    Euclidean distance between points, broadcasting ``a`` against ``b``.

    :param a: positions with (x, y, z) on ``axis``, in m.
    :param b: positions broadcastable against ``a``, in m.
    :return: distances in m.
    """
    return np.sqrt(squared_norm(a - b, axis))


def gain_from_squared_distance(d2, alpha, min_distance=1.0):
    """Path-loss gain from squared distances: max(d^2, d_min^2)^(-alpha / 2)."""
    return np.maximum(d2, min_distance * min_distance) ** (-0.5 * alpha)


def channel_gain(a, b, alpha, min_distance=1.0, axis=-1):
    """
    Path-loss channel gain G_ab = ||a - b||^-alpha, the distance floored at min_distance.

    :param a: transmitter positions (x, y, z on ``axis``), in m.
    :param b: receiver positions, broadcastable against ``a``, in m.
    :param alpha: path-loss exponent (the paper: 2.0).
    :param min_distance: distance floor in m, so co-located nodes get a finite gain.
    :return: linear power gains, dimensionless.
    """
    return gain_from_squared_distance(squared_norm(a - b, axis), alpha, min_distance)


def jamming_interference(receivers, jammers, jammer_power, alpha, min_distance=1.0, axis=-1):
    """
    I_jam(y) = sum_j P_jam G_jy: the jamming power received at each receiver.

    :param receivers: positions with (x, y, z) on ``axis``, in m.
    :param jammers: jammer positions ``(J, 3)`` in m.
    :param jammer_power: power of each jammer, scalar or ``(J,)``, in W.
    :return: received jamming power in W, ``receivers``' shape without ``axis`` (0 when
        there are no jammers).
    """
    jammers = np.asarray(jammers, dtype=float).reshape(-1, 3)
    powers = np.broadcast_to(np.asarray(jammer_power, dtype=float), (len(jammers),))
    x, y, z = _components(np.asarray(receivers, dtype=float), axis)
    shape = np.shape(x)
    d2 = np.empty((len(jammers),) + shape)
    for j, (jx, jy, jz) in enumerate(jammers):  # J is small: one pass per jammer
        d2[j] = (x - jx) ** 2 + (y - jy) ** 2 + (z - jz) ** 2
    gains = gain_from_squared_distance(d2, alpha, min_distance)
    return received_jamming(gains, powers.reshape((-1,) + (1,) * len(shape)))


def received_jamming(gains, jammer_power):
    """
    I_jam = sum_j P_jam G_jy from the jammer-receiver gains (jammers on axis 0).

    For callers that hold the gains already (the world computes them with its other links).

    :param gains: path-loss gains ``(J, ...)``, one row per jammer.
    :param jammer_power: power of each jammer in W, a scalar or broadcastable against
        ``gains`` (``(J, 1, ...)``).
    :return: received jamming power in W, ``gains``' shape without its first axis (0 when
        there are no jammers).
    """
    if len(gains) == 0:
        return np.zeros(np.shape(gains)[1:])
    received = gains * jammer_power
    total = received[0]
    for row in received[1:]:  # jammer by jammer, the order of the sum
        total = total + row
    return total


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
