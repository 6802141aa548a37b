"""
Trained policies on disk, and the greedy policy that flies them.

A policy file (``models/ctde_default.pt``) holds only what execution needs: the stacked
actors' tensors, their sizes, and the world config they were trained in. A full training
checkpoint holds the same actors (plus critic, replay, ...); both load here as a
StackedQNetwork (torch), and both load one agent at a time without torch in
``uav_agent.actor_file`` (what an agent node does).
"""

import numpy as np
import torch
from uav_agent.actor import Actor
from uav_agent.actor_file import POLICY_FORMAT, read_actors
from uav_agent.checkpoint_io import save_atomic
from uav_agent.q_network import StackedQNetwork


def save_policy(path, actors, world_params, extra=None):
    """
    Write a policy file: the actors' state and sizes, and the world's parameters.

    :param actors: a StackedQNetwork.
    :param world_params: the ``world`` section (plain dict) the actors were trained in.
    :param extra: plain values to keep beside (e.g. the command that trained it).
    """
    save_atomic({'format': POLICY_FORMAT, 'num_agents': actors.num_agents,
                 'obs_dim': actors.obs_dim, 'num_actions': actors.num_actions,
                 'hidden': list(actors.hidden),
                 'actors': {k: v.detach().cpu().clone() for k, v in actors.state_dict().items()},
                 'world': dict(world_params), 'extra': dict(extra or {})}, path)


def load_actors(path):
    """
    Return ``(StackedQNetwork, world_params)`` from a policy file or a training checkpoint.

    :raises ValueError: naming the file, if it is not one of ours or its tensors do not fit.
    """
    meta, state, world = read_actors(path)  # the format's one reading, shared with agents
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
