"""The ``training`` section: budget, data collection, exploration, logging, checkpoints."""

import dataclasses
import math

from uav_common.params import build_config, check


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """The training loop: budget, data collection, exploration, logging, checkpoints."""

    total_env_steps: int = 1_200_000
    """*paper*: environment steps of the whole run (summed over worlds)."""
    num_worlds: int = 16
    """B: worlds stepped together per iteration (per tick of a mission through the graph)."""
    update_to_data_ratio: float = 0.0625
    """Learner updates per environment step (1/16: one per iteration of 16 worlds), any B."""
    learning_starts: int = 10_000
    """Environment steps collected before the first update."""
    buffer_size: int = 200_000
    """Replay capacity, in transitions."""
    epsilon_start: float = 1.0
    """Initial exploration rate."""
    epsilon_end: float = 0.05
    """*paper*: final exploration rate."""
    epsilon_fraction: float = 0.5
    """Fraction of the run over which epsilon decays linearly."""
    seed: int = 0
    """Seed of the run (world, networks, exploration, replay; a mission's worlds)."""
    log_every: int = 5_000
    """Environment steps between two rows of metrics.csv."""
    eval_every: int = 50_000
    """Environment steps between two greedy evaluations (also done at the end)."""
    eval_episodes: int = 16
    """Episodes per greedy evaluation (the same seeds every time)."""
    eval_seed: int = 1000
    """Seed of the evaluation episodes (shared with the baselines' evaluation)."""
    checkpoint_every: int = 100_000
    """Environment steps between two checkpoints (also one at the end)."""
    device: str = 'auto'
    """'cpu', 'cuda' or 'auto' (cuda when available)."""
    torch_threads: int = 1
    """uav_train's torch threads (0: torch's default); trainer_node sets its own."""
    update_threads: int = 1
    """uav_train: 2 runs an update's critic half on a thread beside the actors' (same bits)."""

    def __post_init__(self):
        """Check ranges; a bad value is a ConfigError naming the field."""
        for key in ('total_env_steps', 'num_worlds', 'buffer_size', 'log_every', 'eval_every',
                    'eval_episodes', 'checkpoint_every'):
            check(getattr(self, key) >= 1, key, 'must be >= 1')
        check(self.num_worlds <= 4096, 'num_worlds', 'must be <= 4096')
        check(self.update_to_data_ratio > 0, 'update_to_data_ratio', 'must be > 0')
        for key in ('learning_starts', 'seed', 'eval_seed'):
            check(getattr(self, key) >= 0, key, 'must be >= 0')
        check(0 <= self.epsilon_end <= self.epsilon_start <= 1, 'epsilon_end',
              'needs 0 <= epsilon_end <= epsilon_start <= 1')
        check(0 <= self.epsilon_fraction <= 1, 'epsilon_fraction', 'must be in [0, 1]')
        check(self.device in ('auto', 'cpu', 'cuda'), 'device', "must be 'auto', 'cpu' or 'cuda'")
        check(self.torch_threads >= 0, 'torch_threads', 'must be >= 0 (0: torch chooses)')
        check(self.update_threads in (1, 2), 'update_threads', 'must be 1 or 2')

    @property
    def mission_ticks(self):
        """Ticks of a mission through the graph: the budget in steps of B worlds."""
        return math.ceil(self.total_env_steps / self.num_worlds)


def load_train_config(values):
    """Build a TrainConfig from the ``training:`` mapping of a parameter file."""
    return build_config(TrainConfig, values, 'training')
