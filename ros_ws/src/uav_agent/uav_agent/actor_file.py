"""
One agent's actor from a policy file or a training checkpoint, without torch.

Both files hold the stacked actors' state (``StackedQNetwork.state_dict()``: per layer
``weights.<k>`` ``(N, in, out)`` and ``biases.<k>`` ``(N, 1, out)``, then ``obs_norm.mean``
and ``obs_norm.var`` ``(N, obs_dim)`` float64), their sizes and the world they were trained
in. ``agent_tensors`` slices agent i out exactly as ``StackedQNetwork.agent_tensors`` does
(the same float32 values), so an agent node that reads its file here flies what an
in-process evaluation of the same file flies.
"""

import numpy as np
from uav_agent.actor import Actor
from uav_agent.torch_file import read_torch_file

POLICY_FORMAT = 'uav-relay-marl/ctde-policy'
CHECKPOINT_FORMAT = 'uav-relay-marl/ctde-checkpoint-v2'  # v2: reward terms in the replay


def read_actors(path):
    """
    Return ``(meta, state, world)`` of the actors in a policy file or training checkpoint.

    ``meta`` holds ``num_agents``, ``obs_dim``, ``num_actions`` and ``hidden``; ``state`` the
    stacked actors' arrays by name; ``world`` the world section they were trained in.

    :raises ValueError: naming the file, if it is unreadable or holds no actors of ours.
    """
    payload = read_torch_file(path)
    fmt = payload.get('format', '') if isinstance(payload, dict) else ''
    if fmt == POLICY_FORMAT:
        meta, state, world = payload, payload['actors'], payload['world']
    elif fmt == CHECKPOINT_FORMAT:
        meta = payload['actors_meta']
        state, world = payload['learner']['actors'], payload['configs']['world']
    elif fmt.startswith('uav-relay-marl/'):
        raise ValueError(f'{path}: holds no actors ({fmt})')
    else:
        raise ValueError(f'{path}: not a uav-relay-marl checkpoint')
    meta = {'num_agents': int(meta['num_agents']), 'obs_dim': int(meta['obs_dim']),
            'num_actions': int(meta['num_actions']), 'hidden': tuple(meta['hidden'])}
    meta['dueling'] = is_dueling(state, meta['hidden'], meta['num_actions'])
    return meta, dict(state), world


def is_dueling(state, hidden, num_actions):
    """Whether stacked state has a dueling head: its last layer has one output more (V)."""
    last = state.get(f'weights.{len(hidden)}')
    return last is not None and np.shape(last)[-1] == num_actions + 1


def agent_tensors(state, hidden, agent, num_actions):
    """
    Slice agent ``agent``'s actor out of stacked state, as named float32 arrays.

    A dueling head (``learner.dueling``: the last layer's outputs are A_1..A_n, then V) is
    folded into the plain linear layer it equals, Q = V + A - mean(A): the agent flies the
    same two-layer MLP either way.

    :return: ``{'net.<2k>.weight': (out, in), 'net.<2k>.bias': (out,), 'obs_norm.mean',
        'obs_norm.var'}`` in ``torch.nn.Linear`` layout (what ``Actor.load_tensors`` takes).
    """
    tensors = {}
    dueling = is_dueling(state, hidden, num_actions)
    for layer in range(len(hidden) + 1):
        weight = np.asarray(state[f'weights.{layer}'])[agent]
        bias = np.asarray(state[f'biases.{layer}'])[agent, 0]
        if dueling and layer == len(hidden):
            weight, bias = fold_dueling(weight, bias)
        tensors[f'net.{2 * layer}.weight'] = np.ascontiguousarray(weight.T.astype(np.float32))
        tensors[f'net.{2 * layer}.bias'] = bias.astype(np.float32)
    tensors['obs_norm.mean'] = np.asarray(state['obs_norm.mean'])[agent].astype(np.float32)
    tensors['obs_norm.var'] = np.asarray(state['obs_norm.var'])[agent].astype(np.float32)
    return tensors


def fold_dueling(weight, bias):
    """
    Return the ``(in, n)`` weight and ``(n,)`` bias of Q = V + A - mean(A) as one layer.

    :param weight: ``(in, n + 1)`` the advantage columns, then V's; ``bias`` ``(n + 1,)``.
    """
    weight, bias = np.asarray(weight, dtype=np.float64), np.asarray(bias, dtype=np.float64)
    advantage, value = weight[:, :-1], weight[:, -1:]
    folded = advantage + value - advantage.mean(axis=1, keepdims=True)
    return folded, bias[:-1] + bias[-1] - bias[:-1].mean()


def load_agent_actor(path, agent):
    """
    Return ``(Actor, meta, world)``: agent ``agent``'s actor alone, from a file.

    :raises ValueError: naming the file, if it is unreadable, has no agent ``agent``, or its
        tensors are missing, of the wrong shape or not finite.
    """
    meta, state, world = read_actors(path)
    if not 0 <= agent < meta['num_agents']:
        raise ValueError(f'{path}: actors for {meta["num_agents"]} UAVs, no agent {agent}')
    actor = Actor(meta['obs_dim'], meta['num_actions'], meta['hidden'])
    try:
        actor.load_tensors(agent_tensors(state, meta['hidden'], agent, meta['num_actions']))
    except (KeyError, IndexError, ValueError) as error:
        raise ValueError(f'{path}: actor tensors do not fit: {error}') from None
    return actor, meta, world
