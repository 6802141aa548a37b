"""The ``curriculum`` section: the reward-weight controller of ``uav_trainer.curriculum``."""

import dataclasses

from uav_common.params import build_config, check


@dataclasses.dataclass(frozen=True)
class CurriculumConfig:
    """Parameters of the homeostatic reward-weight controller."""

    enabled: bool = True
    """Run the controller at all (off: the world's initial weights throughout)."""
    enable_fraction: float = 0.8
    """*paper*: fraction of the training steps after which the controller starts."""
    set_point_mode: str = 'measured'
    """'measured': set_point_margin x the P_col average at the start; 'fixed': set_point."""
    set_point_margin: float = 1.25
    """Measured mode: the set point is this times the swarm's P_col average at the start."""
    set_point: float = 0.1
    """Fixed mode: the P_col moving average the swarm may keep (risk it may take)."""
    gain: float = 0.05
    """Log-weight change per 100 updates per unit of relative error (an integral gain)."""
    ema_decay: float = 0.99
    """Decay of the moving average of P_col (about 100 steps of memory)."""
    min_scale: float = 0.25
    """Lowest factor the safety weights may fall to, relative to their initial values."""
    max_scale: float = 4.0
    """Highest factor the safety and throughput weights may rise to."""

    def __post_init__(self):
        """Check ranges; a bad value is a ConfigError naming the field."""
        check(0.0 <= self.enable_fraction <= 1.0, 'enable_fraction', 'must be in [0, 1]')
        check(self.set_point > 0, 'set_point', 'must be > 0')
        check(self.set_point_mode in ('measured', 'fixed'), 'set_point_mode',
              f"must be 'measured' or 'fixed', got {self.set_point_mode!r}")
        check(self.set_point_margin > 0, 'set_point_margin', 'must be > 0')
        check(self.gain >= 0, 'gain', 'must be >= 0')
        check(0.0 <= self.ema_decay < 1.0, 'ema_decay', 'must be in [0, 1)')
        check(0 < self.min_scale <= 1.0, 'min_scale', 'must be in (0, 1]')
        check(self.max_scale >= 1.0, 'max_scale', 'must be >= 1')


def load_curriculum_config(values):
    """Build a CurriculumConfig from the ``curriculum:`` mapping of a parameter file."""
    return build_config(CurriculumConfig, values, 'curriculum')
