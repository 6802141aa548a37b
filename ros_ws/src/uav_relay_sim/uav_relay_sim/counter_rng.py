"""
Counter-based random numbers: a pure function of (seed, world index, episode, step, slot).

Each world's randomness is derived by hashing its key with counters (SplitMix64), never
drawn from a shared stream, so world b of a batch gets exactly the numbers it would get
alone, whatever the batch size, and a whole batch is drawn by one vectorised call.
"""

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = (np.uint64(s) for s in (30, 27, 31, 11))


def splitmix64(x):
    """SplitMix64 finaliser of ``x + golden``: a bijective, well-mixed uint64 hash."""
    z = np.asarray(x, dtype=np.uint64) + _GOLDEN
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


def derive_keys(seed, world_ids, episodes):
    """
    Return one uint64 key per world for one episode.

    :param seed: the run's integer seed (>= 0).
    :param world_ids: world indices ``(B,)``.
    :param episodes: episode counter of each world ``(B,)``.
    :return: keys ``(B,)`` uint64.
    """
    with np.errstate(over='ignore'):
        base = splitmix64(np.uint64(seed % 2**64))
        key = splitmix64(base ^ np.asarray(world_ids, dtype=np.uint64))
        return splitmix64(key ^ splitmix64(np.asarray(episodes, dtype=np.uint64)))


def uniform(keys, counter, shape):
    """
    Uniform floats in [0, 1), one block of ``shape`` per key, for draw number ``counter``.

    :param keys: ``(B,)`` uint64 world keys.
    :param counter: the draw's counter (e.g. the episode step times a stream id), scalar or
        ``(B,)``.
    :param shape: the per-world shape of the block.
    :return: ``(B, *shape)`` float64.
    """
    size = int(np.prod(shape))
    with np.errstate(over='ignore'):
        bits = splitmix64(_streams(keys, counter)[:, None] + np.arange(size, dtype=np.uint64))
    return _to_unit(bits).reshape(len(keys), *shape)


def uniform_at(keys, counter, slots):
    """
    Return the floats ``uniform(keys, counter, shape)`` holds at some flat slots only.

    Every slot is hashed on its own, so a few slots cost a few hashes, not whole blocks.

    :param keys: uint64 world keys, broadcastable against ``slots``.
    :param counter: the draw's counter, broadcastable against ``keys``.
    :param slots: flat indices into a world's block of ``shape`` (C order).
    :return: float64 in [0, 1), the broadcast shape of the arguments.
    """
    with np.errstate(over='ignore'):
        bits = splitmix64(_streams(keys, counter) + np.asarray(slots, dtype=np.uint64))
    return _to_unit(bits)


def _streams(keys, counter):
    """Hash each world key with the draw's counter: the base of that draw's block."""
    return splitmix64(np.asarray(keys, dtype=np.uint64)
                      ^ splitmix64(np.asarray(counter, dtype=np.uint64)))


def _to_unit(bits):
    """Turn the top 53 bits of uint64 hashes into floats in [0, 1)."""
    return (bits >> _S11).astype(np.float64) * (1.0 / 2**53)
