"""The centralized critic V_phi(s) over the global state, with its own state statistics."""

from torch import nn
from uav_trainer.q_network import RunningNorm


class Critic(nn.Module):
    """MLP state-value network; normalises s with running statistics stored with it."""

    def __init__(self, state_dim, hidden=(256, 256)):
        """Create ``s -> V(s)``."""
        super().__init__()
        layers, width = [], state_dim
        for size in hidden:
            layers += [nn.Linear(width, size), nn.ReLU()]
            width = size
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)
        self.state_norm = RunningNorm((state_dim,))

    def forward(self, state):
        """Return V(s) ``(batch,)`` for raw states ``(batch, state_dim)``."""
        return self.net(self.state_norm.normalize(state.to(self.net[0].weight.dtype)))[:, 0]
