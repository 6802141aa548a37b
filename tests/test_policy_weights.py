"""The PolicyWeights contract: digest recipe and the checks before an agent uses weights."""

import numpy as np
import pytest
from uav_agent.actor import Actor, architecture_name
from uav_agent.policy_weights import check_weights, weights_digest, WeightsRejected
from uav_trainer.q_network import StackedQNetwork


def message(version=3, agent=1, epoch=0, **changes):
    """Return a valid weights message of agent ``agent`` (as an agent node decodes it)."""
    tensors = {k: v.numpy() for k, v in
               StackedQNetwork(2, 6, 21, (8,)).agent_tensors(agent).items()}
    msg = {'agent_id': agent, 'version': version, 'epoch': epoch,
           'architecture': architecture_name((8,)),
           'tensors': tensors, 'digest_algorithm': 'sha256'}
    msg['digest'] = weights_digest(agent, version, msg['architecture'], tensors)
    msg.update(changes)
    return msg


SHAPES = Actor(6, 21, (8,)).expected_shapes()


def test_a_good_message_passes_and_loads():
    """A correct message passes every check and loads into the agent's network."""
    msg = message()
    check_weights(msg, expected_agent=1, current_version=(0, 2), expected_shapes=SHAPES)
    Actor(6, 21, (8,)).load_tensors(msg['tensors'])


def test_digest_covers_every_part():
    """Changing the agent, version, architecture, a name, a shape or one value changes it."""
    base = message()
    digest = base['digest']
    tensors = base['tensors']
    assert weights_digest(0, 3, base['architecture'], tensors) != digest
    assert weights_digest(1, 4, base['architecture'], tensors) != digest
    assert weights_digest(1, 3, 'mlp:9', tensors) != digest
    renamed = {('x' + k if i == 0 else k): v for i, (k, v) in enumerate(tensors.items())}
    assert weights_digest(1, 3, base['architecture'], renamed) != digest
    reshaped = dict(tensors, **{'net.0.weight': tensors['net.0.weight'].reshape(-1)})
    assert weights_digest(1, 3, base['architecture'], reshaped) != digest
    nudged = dict(tensors, **{'net.2.bias': tensors['net.2.bias'] + np.float32(1e-6)})
    assert weights_digest(1, 3, base['architecture'], nudged) != digest


@pytest.mark.parametrize('changes, current, match', [
    ({'agent_id': 0}, (0, 2), 'for agent 0'),
    ({}, (0, 3), 'not newer'),
    ({}, (0, 7), 'not newer'),
    ({'epoch': 5}, (6, 1), 'not newer'),  # an older trainer's weights, whatever the version
    ({'version': 0}, (0, 0), 'version 0'),
    ({'digest_algorithm': 'md5'}, (0, 2), 'unknown digest'),
    ({'digest': '0' * 64}, (0, 2), 'digest mismatch'),
])
def test_bad_messages_are_rejected(changes, current, match):
    """Wrong agent, old (epoch, version), unknown algorithm, bad digest: rejected, named."""
    with pytest.raises(WeightsRejected, match=match):
        check_weights(message(**changes), 1, current, SHAPES)


def test_a_restarted_trainer_s_weights_are_newer():
    """A new epoch beats any version of an older one: a trainer restarted from v1 publishes."""
    check_weights(message(version=1, epoch=8), 1, (7, 10**9), SHAPES)
    check_weights(message(version=4, epoch=7), 1, (7, 3), SHAPES)


def test_bad_tensors_are_rejected():
    """A wrong shape, a missing tensor or a NaN (even correctly signed) is rejected."""
    for edit, match in (
            (lambda t: t.update({'net.0.weight': np.zeros((8, 7), np.float32)}), 'shape'),
            (lambda t: t.pop('obs_norm.var'), 'names differ'),
            (lambda t: t['net.2.bias'].__setitem__(0, np.nan), 'non-finite')):
        msg = message()
        edit(msg['tensors'])
        msg['digest'] = weights_digest(1, 3, msg['architecture'], msg['tensors'])
        with pytest.raises(WeightsRejected, match=match):
            check_weights(msg, 1, (0, 0), SHAPES)
