"""
The published policy format: what the trainer writes for agents to fly, read without torch.

A policy (``models/ctde_default.pt``, a run's ``policy.pt``) is one dict, written by
``torch.save`` in its zip format (read here by ``uav_agent.torch_file``, no torch):

* ``format``: ``'uav-relay-marl/ctde-policy'``; ``format_version``: 1 (absent in the files
  written before it was recorded, which are version 1 too).
* ``num_agents`` N, ``obs_dim``, ``num_actions``, ``hidden`` (list of widths).
* ``actors``: the N actors stacked, float64 or float32: per layer k ``weights.<k>``
  ``(N, in, out)`` and ``biases.<k>`` ``(N, 1, out)``, then ``obs_norm.mean`` and
  ``obs_norm.var`` ``(N, obs_dim)`` (and ``obs_norm.count``, unused here). A last layer
  with one output more than ``num_actions`` is a dueling head (advantages, then V).
* ``world``: the ``world`` config section (plain values) the actors were trained in.
* ``extra``: plain values kept beside (how it was trained), not read here.

A file may also carry a policy under its top-level key ``policy`` (a training checkpoint
does, ``uav_trainer.checkpoints``); this reader looks there and nowhere else, so it knows
nothing of what else such a file holds. ``agent_tensors`` slices agent i out exactly as
``uav_trainer.q_network.StackedQNetwork.agent_tensors`` does (the same float32 values), so
an agent node that reads its file here flies what an in-process evaluation flies.
"""

import numpy as np
from uav_agent.actor import Actor
from uav_agent.torch_file import read_torch_file

POLICY_FORMAT = 'uav-relay-marl/ctde-policy'
POLICY_VERSION = 1


class NoPolicy(ValueError):
    """A file of this project that carries no published policy (e.g. an older checkpoint)."""

    def __init__(self, message, file_format):
        """Keep the file's ``format`` field beside the message."""
        super().__init__(message)
        self.file_format = file_format


def make_policy(num_agents, obs_dim, num_actions, hidden, actors, world, extra=None):
    """
    Return a policy dict in the published format (what ``read_policy`` reads back).

    :param actors: the stacked actors' arrays by name (numpy arrays or torch tensors).
    :param world: the ``world`` section (plain dict) the actors were trained in.
    :param extra: plain values to keep beside (e.g. the command that trained it).
    """
    return {'format': POLICY_FORMAT, 'format_version': POLICY_VERSION,
            'num_agents': int(num_agents), 'obs_dim': int(obs_dim),
            'num_actions': int(num_actions), 'hidden': [int(h) for h in hidden],
            'actors': dict(actors), 'world': dict(world), 'extra': dict(extra or {})}


def policy_of(payload, path):
    """
    Return the policy dict a file's payload is or carries (under ``policy``).

    :raises NoPolicy: for a file of ours without one; ValueError for a foreign file or a
        policy of a format version this reader does not know, naming the file.
    """
    fmt = payload.get('format', '') if isinstance(payload, dict) else ''
    if fmt != POLICY_FORMAT and isinstance(payload, dict) and isinstance(
            payload.get('policy'), dict) and payload['policy'].get('format') == POLICY_FORMAT:
        payload = payload['policy']
    elif fmt.startswith('uav-relay-marl/') and fmt != POLICY_FORMAT:
        raise NoPolicy(f'{path}: a {fmt} file carries no published policy (training '
                       'checkpoints carry one under "policy" since ctde-checkpoint-v3; '
                       'uav_swarm flies an older one from its exported policy)', fmt)
    elif fmt != POLICY_FORMAT:
        raise ValueError(f'{path}: not a uav-relay-marl policy or checkpoint')
    version = payload.get('format_version', 1)
    if version != POLICY_VERSION:
        raise ValueError(f'{path}: a policy of format version {version}; this reader knows '
                         f'version {POLICY_VERSION}')
    return payload


def unpack_policy(policy, path):
    """
    Return ``(meta, state, world)`` of a policy dict (``policy_of``).

    ``meta`` holds ``num_agents``, ``obs_dim``, ``num_actions``, ``hidden`` and ``dueling``;
    ``state`` the stacked actors' arrays by name; ``world`` the world section.

    :raises ValueError: naming the file, if a field is missing.
    """
    try:
        meta = {'num_agents': int(policy['num_agents']), 'obs_dim': int(policy['obs_dim']),
                'num_actions': int(policy['num_actions']), 'hidden': tuple(policy['hidden'])}
        state, world = dict(policy['actors']), policy['world']
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f'{path}: a policy without a valid {error}') from None
    meta['dueling'] = is_dueling(state, meta['hidden'], meta['num_actions'])
    return meta, state, world


def read_policy(path):
    """
    Return ``(meta, state, world)`` of the policy in a file (``unpack_policy``), no torch.

    :raises ValueError: naming the file, if it is unreadable or holds no policy
        (``NoPolicy`` for a file of ours that carries none).
    """
    return unpack_policy(policy_of(read_torch_file(path), path), path)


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
    Return ``(Actor, meta, world)``: agent ``agent``'s actor alone, from a policy file.

    :raises ValueError: naming the file, if it is unreadable, holds no policy, has no agent
        ``agent``, or its tensors are missing, of the wrong shape or not finite.
    """
    meta, state, world = read_policy(path)
    if not 0 <= agent < meta['num_agents']:
        raise ValueError(f'{path}: actors for {meta["num_agents"]} UAVs, no agent {agent}')
    actor = Actor(meta['obs_dim'], meta['num_actions'], meta['hidden'])
    try:
        actor.load_tensors(agent_tensors(state, meta['hidden'], agent, meta['num_actions']))
    except (KeyError, IndexError, ValueError) as error:
        raise ValueError(f'{path}: actor tensors do not fit: {error}') from None
    return actor, meta, world
