"""
The decentralized actors as the trainer learns them: one MLP Q-network per UAV.

The N actors keep separate parameters theta_i but store them stacked, ``(N, in, out)`` per
layer, so all actors' forward and backward run as one batched matmul in the trainer
(``StackedQNetwork``). Each agent's slice exports alone as plain named float32 tensors in
``torch.nn.Linear`` layout; ``uav_agent.actor.Actor`` (numpy, no torch) loads and flies it,
which is all an agent node holds (read from a policy file by ``uav_agent.policy_format``).
Each actor normalises its observations with its own running statistics, stored with it.
"""

import math

import torch
from torch import nn
from uav_agent.actor import layer_sizes, OBS_CLIP
from uav_agent.policy_format import agent_tensors


class RunningNorm(nn.Module):
    """
    Online mean and variance of inputs (Chan et al.'s parallel merge), per group.

    Buffers ``mean`` and ``var`` have shape ``(*groups, dim)``; ``normalize`` clips the
    standardised value to +-OBS_CLIP.
    """

    def __init__(self, shape, epsilon=1e-4):
        """Start at mean 0, variance 1, with a pseudo-count of ``epsilon``."""
        super().__init__()
        self.register_buffer('mean', torch.zeros(shape, dtype=torch.float64))
        self.register_buffer('var', torch.ones(shape, dtype=torch.float64))
        self.register_buffer('count', torch.tensor(epsilon, dtype=torch.float64))

    @torch.no_grad()
    def update(self, x):
        """Merge a batch ``(batch, *shape)`` into the statistics."""
        x = x.to(torch.float64).reshape(-1, *self.mean.shape)
        batch_mean = x.mean(dim=0)
        batch_var = x.var(dim=0, unbiased=False)
        batch_count = x.shape[0]
        delta = batch_mean - self.mean
        total = self.count + batch_count
        self.mean += delta * batch_count / total
        m2 = self.var * self.count + batch_var * batch_count + delta ** 2 * self.count * (
            batch_count / total)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def normalize(self, x):
        """Return ``(x - mean) / sqrt(var)``, clipped, in ``x``'s dtype."""
        mean, scale = self._in_dtype(x.dtype)
        return ((x - mean) / scale).clamp(-OBS_CLIP, OBS_CLIP)

    def _in_dtype(self, dtype):
        """
        Return the mean and ``sqrt(var + 1e-8)`` in ``dtype``, computed once per change.

        The key is each buffer's identity and version counter, which every in-place write
        (``update``, ``copy_``, ``load_state_dict``) and every move (``.to``) changes.
        """
        key = (dtype, self.mean.device, id(self.mean), self.mean._version, id(self.var),
               self.var._version)
        cached = getattr(self, '_cached', None)
        if cached is None or cached[0] != key:
            with torch.no_grad():
                cached = (key, self.mean.to(dtype), torch.sqrt(self.var + 1e-8).to(dtype))
            self._cached = cached
        return cached[1], cached[2]


class StackedQNetwork(nn.Module):
    """N separate MLP Q-networks, parameters stacked per layer, evaluated in one bmm."""

    def __init__(self, num_agents, obs_dim, num_actions, hidden=(128, 128), generator=None,
                 dueling=False):
        """
        Create N actors, each initialised like ``nn.Linear`` (uniform +-1/sqrt(fan_in)).

        :param num_agents: N.
        :param obs_dim: length of one local observation.
        :param num_actions: number of discrete actions.
        :param hidden: hidden layer widths.
        :param generator: torch.Generator for the initial weights (reproducible runs).
        :param dueling: a dueling head (``learner.dueling``): the last layer gives the
            advantages A and the value V (one output more), Q = V + A - mean(A).
        """
        super().__init__()
        self.num_agents, self.obs_dim, self.num_actions = num_agents, obs_dim, num_actions
        self.hidden = tuple(hidden)
        self.dueling = bool(dueling)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in layer_sizes(obs_dim, hidden, num_actions + self.dueling):
            bound = 1.0 / math.sqrt(fan_in)
            w = torch.empty(num_agents, fan_in, fan_out)
            w.uniform_(-bound, bound, generator=generator)
            b = torch.empty(num_agents, 1, fan_out).uniform_(-bound, bound, generator=generator)
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(b))
        self.obs_norm = RunningNorm((num_agents, obs_dim))

    def forward(self, observations):
        """
        Q-values of every agent for its own observations.

        :param observations: ``(N, batch, obs_dim)`` raw observations, agent-major.
        :return: ``(N, batch, num_actions)`` Q-values.
        """
        x = self.obs_norm.normalize(observations.to(self.weights[0].dtype).transpose(0, 1))
        x = x.transpose(0, 1)
        last = len(self.weights) - 1
        for index, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(b, x, w)
            if index < last:
                x = torch.relu(x)
        if self.dueling:
            advantage, value = x[..., :-1], x[..., -1:]
            return value + advantage - advantage.mean(dim=-1, keepdim=True)
        return x

    def agent_tensors(self, agent):
        """
        Export one agent's actor as named float32 tensors in ``nn.Linear`` layout.

        A dueling head is exported folded into the plain layer it equals (``fold_dueling``).

        :param agent: index i.
        :return: ``{'net.<k>.weight': (out, in), 'net.<k>.bias': (out,),
            'obs_norm.mean': (obs_dim,), 'obs_norm.var': (obs_dim,)}`` (detached copies).
        """
        # The slicing of uav_agent.policy_format, which an agent node uses on the same state
        # read from a file: one recipe, so both give the same float32 values.
        state = {name: value.detach().cpu().numpy() for name, value in self.state_dict().items()}
        return {name: torch.from_numpy(value) for name, value in
                agent_tensors(state, self.hidden, agent, self.num_actions).items()}


def masked_argmax(q_values, mask):
    """Greedy action among the allowed ones: ``argmax`` of Q with masked entries at -inf."""
    return q_values.masked_fill(~mask, float('-inf')).argmax(dim=-1)


def epsilon_greedy(q_values, mask, epsilon, generator=None):
    """
    Epsilon-greedy over the allowed actions only; a masked action is never chosen.

    :param q_values: ``(..., num_actions)`` Q-values.
    :param mask: ``(..., num_actions)`` bool, True where allowed (at least one per row).
    :param epsilon: probability of a uniformly random allowed action.
    :param generator: torch.Generator for the exploration draws.
    :return: ``(...)`` int64 actions.
    """
    greedy = masked_argmax(q_values, mask)
    if epsilon <= 0:
        return greedy
    scores = torch.rand(mask.shape, generator=generator, device=mask.device)
    random_allowed = scores.masked_fill(~mask, -1.0).argmax(dim=-1)
    explore = torch.rand(greedy.shape, generator=generator, device=mask.device) < epsilon
    return torch.where(explore, random_allowed, greedy)
