"""The safety rule, checked by brute force against its definition."""

import numpy as np
from uav_common.policy_interface import move_vectors
from uav_relay_sim.safety import apply_mask, MoveRule


def test_allowed_moves_match_the_rule_by_brute_force():
    """Inside the area and band, >= d_col + longest move from every other UAV's position."""
    rng = np.random.default_rng(0)
    moves = move_vectors(4.0, 2.0)
    rule = MoveRule(moves, 120.0, 15.0, 35.0, 5.0)
    b, n = 40, 6
    positions = np.empty((3, n, b))
    positions[:2] = rng.uniform(0, 120, (2, n, b))
    positions[2] = rng.uniform(15, 35, (n, b))
    positions[:2, :, :5] = rng.uniform(50, 62, (2, n, 5))  # crowded worlds
    alive = rng.random((n, b)) < 0.9
    allowed = rule.allowed_moves(positions, alive)
    for world in range(b):
        for i in range(n):
            for m in range(1, 7):
                target = positions[:, i, world] + moves[m]
                inside = (0 <= target[0] <= 120 and 0 <= target[1] <= 120
                          and 15 <= target[2] <= 35)
                clear = all(np.linalg.norm(target - positions[:, j, world]) >= 9.0
                            for j in range(n) if j != i)
                assert allowed[m - 1, i, world] == (inside and clear and alive[i, world])
    assert not allowed.all() and allowed.any()


def test_apply_mask_replaces_masked_actions_by_stay():
    """A masked action becomes Stay at its power level; allowed ones pass unchanged."""
    mask = np.ones((1, 2, 21), dtype=bool)
    mask[0, 0, 3:] = False  # UAV 0 may only stay
    safe, overridden = apply_mask(np.array([[5, 5]]), mask, 3)
    assert safe.tolist() == [[2, 5]] and overridden.tolist() == [[True, False]]
