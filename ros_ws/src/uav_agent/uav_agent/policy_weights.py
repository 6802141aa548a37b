"""
The PolicyWeights contract: the digest recipe and the checks an agent makes before use.

The trainer publishes each agent's actor as named float32 tensors with a monotonic version
and a digest (never pickled bytes). Before an agent flies new weights it checks them here;
a rejected message leaves it flying the weights it had. Pure: numpy and hashlib only.

Digest (sha256, lowercase hex) over, in order: ``agent_id``, ``version`` and
``architecture`` as decimal/text lines, then for every tensor in message order its name
line, its shape as little-endian uint32 values and its data as little-endian float32.
"""

import hashlib

import numpy as np

DIGEST_ALGORITHM = 'sha256'


class WeightsRejected(ValueError):
    """A weights message failed a check; the message says which one."""


def weights_digest(agent_id, version, architecture, tensors):
    """
    Return the digest of a weights message.

    :param tensors: ordered ``{name: array}`` (shapes taken from the arrays).
    """
    digest = hashlib.sha256(f'{int(agent_id)}\n{int(version)}\n{architecture}\n'.encode())
    for name, value in tensors.items():
        value = np.asarray(value)
        digest.update(f'{name}\n'.encode())
        digest.update(np.asarray(value.shape, dtype='<u4').tobytes())
        digest.update(np.ascontiguousarray(value, dtype='<f4').tobytes())
    return digest.hexdigest()


def check_weights(message, expected_agent, current_version, expected_shapes):
    """
    Check a decoded weights message before it is used; raise WeightsRejected if it fails.

    :param message: dict with ``agent_id``, ``version``, ``architecture``, ``tensors``
        (ordered name -> array), ``digest_algorithm`` and ``digest``.
    :param expected_agent: the agent's own index.
    :param current_version: the version it flies now (0 for none).
    :param expected_shapes: ``{name: shape}`` its network accepts.
    """
    if message['agent_id'] != expected_agent:
        raise WeightsRejected(f'weights for agent {message["agent_id"]}, '
                              f'this is agent {expected_agent}')
    if message['version'] <= current_version:
        raise WeightsRejected(f'version {message["version"]} is not newer than the current '
                              f'{current_version}')
    if message['digest_algorithm'] != DIGEST_ALGORITHM:
        raise WeightsRejected(f'unknown digest algorithm {message["digest_algorithm"]!r}')
    tensors = message['tensors']
    if set(tensors) != set(expected_shapes):
        raise WeightsRejected(f'tensor names differ: missing '
                              f'{sorted(set(expected_shapes) - set(tensors))}, extra '
                              f'{sorted(set(tensors) - set(expected_shapes))}')
    for name, shape in expected_shapes.items():
        value = np.asarray(tensors[name])
        if value.shape != tuple(shape):
            raise WeightsRejected(f'tensor {name} has shape {value.shape}, expected '
                                  f'{tuple(shape)}')
        if not np.isfinite(value).all():
            raise WeightsRejected(f'tensor {name} has non-finite values')
    expected = weights_digest(message['agent_id'], message['version'],
                              message['architecture'], tensors)
    if message['digest'] != expected:
        raise WeightsRejected('digest mismatch: the tensors are not the ones that were signed')
