"""
Trained policies on disk as the trainer writes and reads them, and the greedy policy.

A policy file (``models/ctde_default.pt``) holds only what execution needs, in the
published format of ``uav_agent.policy_format``: the stacked actors' tensors, their sizes,
and the world config they were trained in. A training checkpoint holds the same actors
(plus critic, replay, ...); both load here as a StackedQNetwork (torch). An agent node
reads one agent at a time from the same files without torch (``uav_agent.policy_format``).
"""

import numpy as np
import torch
from uav_agent.actor import Actor
from uav_agent.policy_format import make_policy, NoPolicy, policy_of, unpack_policy
from uav_agent.torch_file import read_torch_file
from uav_trainer.checkpoint_io import save_atomic
from uav_trainer.checkpoints import CHECKPOINT_FORMATS, checkpoint_policy
from uav_trainer.q_network import StackedQNetwork


def save_policy(path, actors, world_params, extra=None):
    """
    Write a policy file: the actors' state and sizes, and the world's parameters.

    :param actors: a StackedQNetwork.
    :param world_params: the ``world`` section (plain dict) the actors were trained in.
    :param extra: plain values to keep beside (e.g. the command that trained it).
    """
    state = {k: v.detach().cpu().clone() for k, v in actors.state_dict().items()}
    save_atomic(make_policy(actors.num_agents, actors.obs_dim, actors.num_actions,
                            actors.hidden, state, world_params, extra), path)


def read_actors(path):
    """
    Return ``(meta, state, world)`` of the actors in a policy file or any training checkpoint.

    A checkpoint of every readable version (``CHECKPOINT_FORMATS``) is read, older ones
    without their own published policy included.

    :raises ValueError: naming the file, if it is unreadable or holds no actors of ours.
    """
    payload = read_torch_file(path)
    try:
        policy = policy_of(payload, path)
    except NoPolicy as error:
        if error.file_format not in CHECKPOINT_FORMATS:
            raise ValueError(f'{path}: holds no actors ({error.file_format})') from None
        try:
            policy = checkpoint_policy(payload)
        except KeyError as missing:
            raise ValueError(f'{path}: a {error.file_format} file without {missing}') \
                from None
    return unpack_policy(policy, path)


def load_actors(path):
    """
    Return ``(StackedQNetwork, world_params)`` from a policy file or a training checkpoint.

    :raises ValueError: naming the file, if it is not one of ours or its tensors do not fit.
    """
    meta, state, world = read_actors(path)
    actors = StackedQNetwork(meta['num_agents'], meta['obs_dim'], meta['num_actions'],
                             meta['hidden'], dueling=meta['dueling'])
    try:
        actors.load_state_dict({name: torch.from_numpy(np.asarray(value))
                                for name, value in state.items()})
    except RuntimeError as error:
        raise ValueError(f'{path}: actor tensors do not fit: {error}') from None
    for name, tensor in actors.state_dict().items():
        if tensor.is_floating_point() and not torch.isfinite(tensor).all():
            raise ValueError(f'{path}: tensor {name} has non-finite values')
    actors.eval()
    return actors, world


def export_policy(source, path):
    """
    Write the actors of a policy file or training checkpoint as a policy file at ``path``.

    For a checkpoint written before checkpoints carried a published policy (v2): what an
    agent node flies from it.

    :raises ValueError: naming ``source``, as ``load_actors`` does.
    """
    actors, world = load_actors(source)
    save_policy(path, actors, world, extra={'exported_from': str(source)})


def agent_actor(actors, agent):
    """Return agent ``agent``'s actor alone, as the Actor its agent node holds."""
    actor = Actor(actors.obs_dim, actors.num_actions, actors.hidden)
    actor.load_tensors({k: v.numpy() for k, v in actors.agent_tensors(agent).items()})
    return actor


class GreedyActorPolicy:
    """
    Fly stacked actors greedily (epsilon = 0) on local observations only.

    Each agent flies its own exported slice (``agent_actor``) through ``Actor.greedy``,
    the very computation of an agent node, so an in-process evaluation and a mission
    through the ROS graph choose the same actions bit for bit.
    """

    name = 'ctde'

    def __init__(self, actors):
        """Wrap a StackedQNetwork (each agent's slice is copied out)."""
        self.agents = [agent_actor(actors, i) for i in range(actors.num_agents)]

    def __call__(self, view):
        """Return ``(B, N)`` greedy allowed actions from ``view.observations`` and the mask."""
        return np.stack([actor.greedy(view.observations[:, i], view.action_mask[:, i])
                         for i, actor in enumerate(self.agents)], axis=1)
