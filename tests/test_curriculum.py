"""The homeostatic curriculum controller."""

import math

import pytest
from uav_common.curriculum_config import CurriculumConfig, load_curriculum_config
from uav_common.params import ConfigError
from uav_common.world_config import WorldConfig
from uav_trainer.curriculum import HomeostaticController

INITIAL = {k: getattr(WorldConfig(), k) for k in (
    'w_thr', 'w_coop', 'w_col', 'w_fly', 'alpha_thr', 'alpha_assign', 'alpha_col')}


def test_weights_stay_fixed_before_the_enable_step():
    """*paper*: enabled only after 80 % of the steps."""
    controller = HomeostaticController(CurriculumConfig(), INITIAL, total_steps=1000)
    assert controller.enable_step == 800
    for step in range(800):
        weights = controller.update(step, 0.0)
    assert weights == INITIAL


def test_safe_swarm_shifts_focus_to_performance_within_bounds():
    """Below the set point: safety weights fall, throughput weight rises, both bounded."""
    config = CurriculumConfig(enable_fraction=0.0)
    controller = HomeostaticController(config, INITIAL, total_steps=100)
    for step in range(20000):
        weights = controller.update(step, 0.0)
    assert weights['w_col'] == pytest.approx(INITIAL['w_col'] * config.min_scale)
    assert weights['alpha_col'] == pytest.approx(INITIAL['alpha_col'] * config.min_scale)
    assert weights['w_thr'] == pytest.approx(INITIAL['w_thr'] / config.min_scale)
    assert weights['w_coop'] == INITIAL['w_coop'] and weights['w_fly'] == INITIAL['w_fly']


def test_risky_swarm_shifts_focus_back_to_safety():
    """Above the set point: safety weights rise again (up to max_scale)."""
    config = CurriculumConfig(enable_fraction=0.0)
    controller = HomeostaticController(config, INITIAL, total_steps=100)
    for step in range(500):
        controller.update(step, 0.0)
    lowered = controller.weights()['w_col']
    for step in range(500, 40000):
        weights = controller.update(step, 10 * config.set_point)
    assert weights['w_col'] > lowered
    assert weights['w_col'] == pytest.approx(INITIAL['w_col'] * config.max_scale)


def test_state_round_trip_and_bad_input():
    """The controller's state survives a checkpoint; a NaN penalty is an error."""
    controller = HomeostaticController(CurriculumConfig(enable_fraction=0.0), INITIAL, 10)
    for step in range(50):
        controller.update(step, 0.01)
    restored = HomeostaticController(CurriculumConfig(enable_fraction=0.0), INITIAL, 10)
    restored.load_state_dict(controller.state_dict())
    assert restored.weights() == controller.weights()
    with pytest.raises(ValueError, match='not finite'):
        controller.update(51, math.nan)
    with pytest.raises(ConfigError, match='curriculum.enable_fraction'):
        load_curriculum_config({'enable_fraction': 1.5})
