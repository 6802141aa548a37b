"""The planner reference: coordinate ascent on R_t with the world itself as the model."""

import itertools

import numpy as np
import pytest
from uav_agent.planner import PlannerPolicy, replicate_state
from uav_common.baseline_config import BaselineConfig
from uav_common.policy_interface import PolicyView
from uav_common.world_config import WorldConfig
from uav_relay_sim.world import RelayWorld

CONFIG = WorldConfig(num_uavs=2, num_pairs=1, obs_num_users=2)


def hand_made_world():
    """Two UAVs and one pair: UAV 0 over the pair's midpoint, UAV 1 far away."""
    world = RelayWorld(CONFIG, 1)
    world.reset(0)
    current = world.place(uav_positions=[[[60.0, 60.0, 15.0], [110.0, 110.0, 35.0]]],
                          source_positions=[[[50.0, 60.0, 0.0]]],
                          destination_positions=[[[70.0, 60.0, 0.0]]])
    return world, current


def one_step_rewards(world, joint_actions):
    """Return R_t of each joint action ``(K, N)`` from the world's current state."""
    model = RelayWorld(CONFIG, len(joint_actions))
    model.load_state_dict(replicate_state(world.state_dict(), len(joint_actions)))
    return model.step(np.asarray(joint_actions)).global_reward


def test_planner_finds_the_best_joint_action_of_a_hand_made_case():
    """Brute force over all 21 x 21 joint actions: the planner picks the best one."""
    world, current = hand_made_world()
    planner = PlannerPolicy(CONFIG, BaselineConfig())
    actions = planner(PolicyView(current.observations, current.action_mask,
                                 world.snapshot(), world))
    every = np.array(list(itertools.product(range(21), repeat=2)))
    rewards = one_step_rewards(world, every)
    chosen = one_step_rewards(world, actions)[0]
    assert chosen == pytest.approx(rewards.max(), rel=1e-12)
    # The relaying UAV 0 transmits at the highest power: the downlink is the bottleneck.
    assert actions[0, 0] % 3 == 2
    # The plan leaves the world it read untouched.
    np.testing.assert_array_equal(world.current().state, current.state)


def test_planner_is_a_coordinate_wise_optimum_and_beats_its_start():
    """No single UAV can improve R_t alone, and the plan is no worse than Safe-Greedy's."""
    config = WorldConfig()
    world = RelayWorld(config, 4)
    current = world.reset(7)
    planner = PlannerPolicy(config, BaselineConfig(), sweeps=3)
    view = PolicyView(current.observations, current.action_mask, world.snapshot(), world)
    actions = planner(view)
    start = planner.start(view)

    def rewards(joint):
        model = RelayWorld(config, 4)
        model.load_state_dict(world.state_dict())
        return model.step(np.asarray(joint)).global_reward
    best = rewards(actions)
    assert (best >= rewards(start) - 1e-12).all()
    for uav in range(5):
        for action in range(21):
            other = actions.copy()
            other[:, uav] = action
            assert (rewards(other) <= best + 1e-9).all()


def test_planner_needs_the_world():
    """A PolicyView without the world is a clear error."""
    world, current = hand_made_world()
    with pytest.raises(ValueError, match='needs the world'):
        PlannerPolicy(CONFIG, BaselineConfig())(
            PolicyView(current.observations, current.action_mask, world.snapshot()))
