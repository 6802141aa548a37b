"""
The PolicyWeights contract: the digest recipe and the checks an agent makes before use.

The trainer publishes each agent's actor as named float32 tensors with a monotonic version
and a digest (never pickled bytes). Before an agent flies new weights it checks them here;
a rejected message leaves it flying the weights it had. Pure (no rclpy): numpy, hashlib and
the generated PolicyWeights message class.

Digest (sha256, lowercase hex) over, in order: ``agent_id``, ``version`` and
``architecture`` as decimal/text lines, then for every tensor in message order its name
line, its shape as little-endian uint32 values and its data as little-endian float32.
"""

import array
import hashlib

import numpy as np
from uav_msgs.msg import PolicyWeights, Tensor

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
    :param current_version: ``(epoch, version)`` of the weights it flies now ((0, 0) for
        none); the message's ``(epoch, version)`` must be newer (lexicographic order).
    :param expected_shapes: ``{name: shape}`` its network accepts.
    """
    if message['agent_id'] != expected_agent:
        raise WeightsRejected(f'weights for agent {message["agent_id"]}, '
                              f'this is agent {expected_agent}')
    if message['version'] < 1:
        raise WeightsRejected("version 0 is not a trainer's version (they start at 1)")
    order = (message['epoch'], message['version'])
    if order <= tuple(current_version):
        raise WeightsRejected(f'(epoch, version) {order} is not newer than the current '
                              f'{tuple(current_version)}')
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
        if name.endswith('.var') and (value < 0).any():
            raise WeightsRejected(f'tensor {name} has negative variances')
    expected = weights_digest(message['agent_id'], message['version'],
                              message['architecture'], tensors)
    if message['digest'] != expected:
        raise WeightsRejected('digest mismatch: the tensors are not the ones that were signed')


def weights_message(agent_id, version, architecture, obs_dim, num_actions, tensors, epoch=0):
    """
    Build the PolicyWeights message of one agent, with its ``weights_digest``.

    (Its mission tag is set when it is published: ``uav_common.auth``.)

    :param tensors: ordered ``{name: float32 array}`` (``StackedQNetwork.agent_tensors``).
    """
    tensors = {name: np.ascontiguousarray(np.asarray(value), dtype='<f4')
               for name, value in tensors.items()}
    message = PolicyWeights()
    message.agent_id, message.version = int(agent_id), int(version)
    message.epoch = int(epoch)
    message.architecture = architecture
    message.obs_dim, message.num_actions = int(obs_dim), int(num_actions)
    message.tensors = [Tensor(name=name, shape=array.array('I', value.shape),
                              data=array.array('f', value.tobytes()))
                       for name, value in tensors.items()]
    message.digest_algorithm = DIGEST_ALGORITHM
    message.digest = weights_digest(agent_id, version, architecture, tensors)
    return message


def read_weights_message(message):
    """
    Decode a PolicyWeights message into the dict ``check_weights`` takes.

    :raises WeightsRejected: if a tensor's data does not fill its shape, or a name repeats.
    """
    tensors = {}
    for tensor in message.tensors:
        shape = tuple(int(d) for d in tensor.shape)
        data = np.frombuffer(tensor.data, dtype=np.float32) if len(tensor.data) else (
            np.zeros(0, np.float32))
        if data.size != int(np.prod(shape)):
            raise WeightsRejected(f'tensor {tensor.name} has {data.size} values for shape '
                                  f'{shape}')
        if tensor.name in tensors:
            raise WeightsRejected(f'tensor {tensor.name} appears twice')
        tensors[tensor.name] = data.reshape(shape)
    return {'agent_id': int(message.agent_id), 'version': int(message.version),
            'epoch': int(message.epoch),
            'architecture': message.architecture, 'tensors': tensors,
            'digest_algorithm': message.digest_algorithm, 'digest': message.digest}
