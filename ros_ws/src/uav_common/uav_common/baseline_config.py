"""The ``baselines`` section: the gains of the heuristic policies (``uav_agent.baselines``)."""

import dataclasses

from uav_common.params import build_config, check


@dataclasses.dataclass(frozen=True)
class BaselineConfig:
    """Gains of the heuristic baselines (the paper gives their form, not their numbers)."""

    repulsion_radius_m: float = 20.0
    """Safe-Greedy: UAVs closer than this, in m, push each other away."""
    repulsion_gain: float = 3.0
    """Safe-Greedy: strength of the repulsion relative to the unit attraction."""
    spacing_gain: float = 1.0
    """Spacing-Coop: strength of the tanh spacing term relative to the unit attraction."""
    spacing_scale_m: float = 10.0
    """Spacing-Coop: distance scale of the tanh, in m."""
    stay_threshold: float = 0.3
    """A move must point at least this much (cosine) along the desired direction."""

    def __post_init__(self):
        """Check ranges; a bad value is a ConfigError naming the field."""
        for key in ('repulsion_radius_m', 'spacing_scale_m'):
            check(getattr(self, key) > 0, key, 'must be > 0')
        for key in ('repulsion_gain', 'spacing_gain'):
            check(getattr(self, key) >= 0, key, 'must be >= 0')
        check(0 <= self.stay_threshold < 1, 'stay_threshold', 'must be in [0, 1)')


def load_baseline_config(values):
    """Build a BaselineConfig from the ``baselines:`` mapping of a parameter file."""
    return build_config(BaselineConfig, values, 'baselines')
