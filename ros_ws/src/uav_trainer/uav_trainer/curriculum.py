"""
The homeostatic curriculum: reward weights that shift from safety to performance.

Before ``enable_step`` the weights stay at their initial, safety-heavy values. From then on
the controller watches an exponential moving average of the collision-risk penalty P_col
and keeps it below a set point: while the swarm is safer than the set point it lowers the
safety weights (w_col, alpha_col) and raises the throughput weights (w_thr, alpha_thr),
multiplicatively, within bounds; only while P_col is above the set point does it shift back
toward safety. The set point is by default *measured*: ``set_point_margin`` times the
swarm's own P_col average when the controller starts, so "safe" means "no riskier than the
policy the safety-heavy weights produced" (a fixed number has no meaning across worlds: 0.1
was below what even the safest heuristic flies here, which turned the curriculum around).
The learner reads the weights from ``weights()`` when it samples a batch.
"""

import math

from uav_common.reward_terms import WEIGHT_NAMES


class HomeostaticController:
    """Adapts reward weights from the observed collision-risk penalty; pure and picklable."""

    def __init__(self, config, initial_weights, total_steps):
        """
        Start at ``initial_weights``, enabled after ``enable_fraction * total_steps``.

        :param config: a CurriculumConfig.
        :param initial_weights: mapping with every name of WEIGHT_NAMES.
        :param total_steps: the training budget in environment steps.
        """
        self.config = config
        self.initial = {k: float(initial_weights[k]) for k in WEIGHT_NAMES}
        self.enable_step = int(math.ceil(config.enable_fraction * total_steps))
        self.log_scale = 0.0
        self.ema = None
        self.measured = None  # the measured set point, fixed when the controller starts

    def set_point(self):
        """Return the P_col set point in force (NaN while a measured one is not yet fixed)."""
        if self.config.set_point_mode == 'fixed':
            return self.config.set_point
        return math.nan if self.measured is None else self.measured

    def update(self, step, collision_penalty):
        """
        Feed the mean P_col of one step; return the weights to use from now on.

        :param step: environment steps taken so far.
        :param collision_penalty: mean P_col over the worlds of this step.
        """
        if not math.isfinite(collision_penalty):
            raise ValueError(f'curriculum: collision penalty is not finite: {collision_penalty}')
        decay = self.config.ema_decay
        self.ema = (collision_penalty if self.ema is None
                    else decay * self.ema + (1.0 - decay) * collision_penalty)
        if self.config.enabled and step >= self.enable_step:
            if self.config.set_point_mode == 'measured' and self.measured is None:
                # A swarm with no risk at all still needs a positive set point.
                self.measured = max(self.config.set_point_margin * self.ema, 1e-6)
            set_point = self.set_point()
            error = (set_point - self.ema) / set_point
            self.log_scale += self.config.gain * 0.01 * max(-1.0, min(1.0, error))
            low = math.log(self.config.min_scale)
            high = math.log(self.config.max_scale)
            self.log_scale = max(-high, min(-low, self.log_scale))
        return self.weights()

    def weights(self):
        """Return the current weights: safety scaled by 1/s, throughput by s (s = scale)."""
        scale = math.exp(self.log_scale)
        weights = dict(self.initial)
        for key in ('w_col', 'alpha_col'):
            weights[key] = self.initial[key] / scale
        for key in ('w_thr', 'alpha_thr'):
            weights[key] = self.initial[key] * min(scale, self.config.max_scale)
        return weights

    def state_dict(self):
        """Return the controller's state as plain values (for checkpoints)."""
        return {'log_scale': self.log_scale, 'ema': self.ema, 'enable_step': self.enable_step,
                'measured': self.measured}

    def load_state_dict(self, state):
        """Restore the state saved by ``state_dict``."""
        self.log_scale = float(state['log_scale'])
        self.ema = None if state['ema'] is None else float(state['ema'])
        self.enable_step = int(state['enable_step'])
        measured = state.get('measured')
        self.measured = None if measured is None else float(measured)
