"""The swarm's messages: numpy in, message out, the same numpy back, and bad ones named."""

import types

import numpy as np
import pytest
from uav_agent.actor import Actor
from uav_agent.policy_weights import check_weights, read_weights_message, weights_message
from uav_agent.policy_weights import WeightsRejected
from uav_common.params import ConfigError, sections_from_parameters
from uav_common.swarm_config import SwarmConfig
from uav_common.swarm_messages import (action_bytes, action_message, MessageError,
                                       observation_bytes,
                                       observation_message, read, read_action,
                                       read_observation, read_transition, read_world_state,
                                       transition_message, world_state_message)
from uav_common.world_config import load_world_config, WorldConfig
from uav_relay_sim.world import RelayWorld
from uav_trainer.policy_file import agent_actor, load_actors
from workspace import REPO_ROOT

OBS_DIM = WorldConfig().obs_dim


@pytest.fixture
def stepped():
    """Return a world of 3 worlds, its reset and one step of random actions."""
    world = RelayWorld(WorldConfig(), 3)
    first = world.reset(1)
    actions = np.random.default_rng(0).integers(0, 21, (3, 5))
    return world, first, world.step(actions)


def test_observation_and_action_round_trip(stepped):
    """An agent gets back exactly its observation and mask; the sim its actions."""
    _, first, _ = stepped
    message = observation_message(3, 2, first.observations[:, 2], first.action_mask[:, 2],
                                  np.array([True, False, True]), 3.0)
    obs, mask = read_observation(message, 2, OBS_DIM, 21)
    assert np.array_equal(obs, first.observations[:, 2]) and obs.dtype == np.float32
    assert np.array_equal(mask, first.action_mask[:, 2])
    assert (message.header.stamp.sec, message.tick) == (3, 3)
    action = action_message(3, 2, np.array([0, 20, 7]), 5, 0.1, 'ctde', 3.0)
    assert read_action(action, 3, 21).tolist() == [0, 20, 7]


@pytest.mark.parametrize('num_worlds, obs_dim', [(1, 21), (3, 91), (64, 5), (0, 21)])
def test_observation_bytes_are_the_message_rclpy_reads_and_writes(num_worlds, obs_dim):
    """The simulator's hand-written CDR decodes to observation_message's, at its length."""
    from rclpy.serialization import deserialize_message, serialize_message
    from uav_msgs.msg import Observation
    rng = np.random.default_rng(num_worlds)
    obs = rng.normal(size=(num_worlds, obs_dim)).astype(np.float32)
    mask, starts = rng.random((num_worlds, 21)) < 0.5, rng.random(num_worlds) < 0.5
    for tick, sim_time in ((0, 0.0), (7, 3.25), (2**40 + 3, 1e5 + 0.1)):
        expected = observation_message(tick, 4, obs, mask, starts, sim_time)
        data = observation_bytes(tick, 4, obs, mask, starts, sim_time)
        # rclpy leaves its padding bytes uninitialised: compare the decoded messages.
        assert deserialize_message(data, Observation) == expected
        assert len(data) == len(serialize_message(expected))
    got, got_mask = read_observation(deserialize_message(data, Observation), 4, obs_dim, 21)
    assert np.array_equal(got, obs) and np.array_equal(got_mask, mask)


@pytest.mark.parametrize('num_worlds', [1, 3, 256, 0])
def test_action_bytes_are_the_message_rclpy_reads_and_writes(num_worlds):
    """An agent's hand-written Action decodes to action_message's, at its length, tagged."""
    from rclpy.serialization import deserialize_message, serialize_message
    from uav_common.auth import MissionKey, open_message, sign_serialized
    from uav_msgs.msg import Action
    actions = np.random.default_rng(num_worlds).integers(0, 21, num_worlds)
    key = MissionKey(bytes(range(32)), 'mission-7')
    for tick, version, epsilon, name, sim_time, dropped in (
            (0, 0, 0.0, 'ctde', 0.0, 0), (9, 3, 0.25, '', 4.5, 2),
            (2**40 + 1, 2**33, 1.0, 'spacing_coop_p1', 1e5 + 0.1, 2**31)):
        arguments = (tick, 3, actions, version, epsilon, name, sim_time)
        expected = action_message(*arguments, dropped_messages=dropped)
        data = action_bytes(*arguments, dropped_messages=dropped)
        # rclpy leaves its padding bytes uninitialised: compare the decoded messages.
        assert deserialize_message(data, Action) == expected
        assert len(data) == len(serialize_message(expected))
        assert sign_serialized(None, data, Action) is data
        signed = sign_serialized(key, data, Action)
        opened = open_message(key, signed, Action)  # the tag checks
        assert read_action(opened, num_worlds, 21).tolist() == actions.tolist()
        assert (opened.tick, opened.policy_version, opened.policy_name) == (tick, version, name)
        assert signed[36:] == data[36:] and signed[4:36] != data[4:36]
    with pytest.raises(ValueError, match=r'actions must fit uint8, got -1 \.\. 3'):
        action_bytes(0, 0, np.array([3, -1]), 0, 0.0, 'ctde', 0.0)
    with pytest.raises(ValueError, match='got 0 .. 256'):
        action_bytes(0, 0, np.array([0, 256]), 0, 0.0, 'ctde', 0.0)


def test_bad_observations_and_actions_are_named(stepped):
    """Another agent's, other sizes, a wrong length, NaN, an empty mask row, a bad action."""
    _, first, _ = stepped
    obs, mask = first.observations[:, 0], first.action_mask[:, 0]
    message = observation_message(0, 0, obs, mask, np.ones(3, bool), 0.0)
    with pytest.raises(MessageError, match='for agent 0 on agent 1'):
        read_observation(message, 1, OBS_DIM, 21)
    with pytest.raises(MessageError, match=f'this agent expects {OBS_DIM + 1}'):
        read_observation(message, 0, OBS_DIM + 1, 21)
    message.observation = message.observation[:-1]
    with pytest.raises(MessageError, match=f'Observation.observation: {3 * OBS_DIM - 1} values'):
        read_observation(message, 0, OBS_DIM, 21)
    nan = obs.copy()
    nan[1, 3] = np.nan
    with pytest.raises(MessageError, match='non-finite'):
        read_observation(observation_message(0, 0, nan, mask, np.ones(3, bool), 0.0),
                         0, OBS_DIM, 21)
    empty = mask.copy()
    empty[2] = False
    with pytest.raises(MessageError, match='allows no action'):
        read_observation(observation_message(0, 0, obs, empty, np.ones(3, bool), 0.0),
                         0, OBS_DIM, 21)
    with pytest.raises(MessageError, match='outside'):
        read_action(action_message(0, 0, np.array([0, 21, 1]), 0, 0.0, '', 0.0), 3, 21)
    with pytest.raises(MessageError, match='2 values, expected 3'):
        read_action(action_message(0, 0, np.array([0, 1]), 0, 0.0, '', 0.0), 3, 21)


def test_flags_travel_as_bytes_and_a_bad_flag_is_named(stepped):
    """Masks are uint8 0/1 on the wire; a 2 is refused; a bool list (bool[]) still reads."""
    _, first, _ = stepped
    obs, mask = first.observations[:, 1], first.action_mask[:, 1]
    message = observation_message(0, 1, obs, mask, np.ones(3, bool), 0.0)
    assert bytes(message.action_mask) == mask.astype(np.uint8).tobytes()
    garbled = bytearray(message.action_mask)
    garbled[5] = 2
    message.action_mask = bytes(garbled)
    with pytest.raises(MessageError, match='Observation.action_mask: a flag of 2'):
        read_observation(message, 1, OBS_DIM, 21)
    old = types.SimpleNamespace(action_mask=mask.ravel().tolist())  # a bool[] field, as
    assert np.array_equal(read(old, 'action_mask', bool, mask.shape), mask)  # before


def test_world_state_round_trip_is_exact(stepped):
    """Positions travel in float64: a heuristic reads exactly what the world holds."""
    world, _, _ = stepped
    snapshot = world.snapshot()
    back = read_world_state(world_state_message(1, snapshot, 0.5, 1.0))
    assert set(back) == set(snapshot)
    for key, value in snapshot.items():
        assert np.array_equal(back[key], value), key


def test_transition_round_trip(stepped):
    """The trainer gets the tick's transition of every world, field by field."""
    _, first, step = stepped
    batch = {'state': first.state, 'observations': first.observations,
             'actions': step.info['applied_actions'], 'global_reward': step.global_reward,
             'individual_rewards': step.individual_rewards,
             'global_terms': step.info['global_terms'],
             'individual_terms': step.info['individual_terms'], 'next_state': step.state,
             'next_observations': step.observations, 'next_action_mask': step.action_mask,
             'terminated': step.terminated, 'truncated': step.truncated,
             'policy_versions': np.arange(5, dtype=np.uint64)}
    message = transition_message(4, batch, 4.0)
    back = read_transition(message, 5, first.state.shape[1], OBS_DIM, 21)
    for key, value in batch.items():
        want = value.astype(np.float32) if value.dtype == np.float64 else value
        assert np.array_equal(back[key], want), key
    with pytest.raises(MessageError, match='expected'):
        read_transition(message, 4, first.state.shape[1], OBS_DIM, 21)
    message.next_state = message.next_state[:-2]
    with pytest.raises(MessageError, match='Transition.next_state'):
        read_transition(message, 5, first.state.shape[1], OBS_DIM, 21)


def test_weights_over_the_wire_give_the_same_actor():
    """Exported, sent, checked and loaded: the agent's actor computes the same Q-values."""
    actors, trained_world = load_actors(REPO_ROOT / 'models' / 'ctde_default.pt')
    obs_dim = load_world_config(overrides=trained_world).obs_dim
    tensors = {k: v.numpy() for k, v in actors.agent_tensors(3).items()}
    architecture = 'mlp:' + '-'.join(str(w) for w in actors.hidden)
    message = weights_message(3, 9, architecture, obs_dim, 21, tensors)
    decoded = read_weights_message(message)
    actor = Actor(obs_dim, 21, actors.hidden)
    check_weights(decoded, 3, (0, 8), actor.expected_shapes())
    actor.load_tensors(decoded['tensors'])
    observations = np.random.default_rng(0).normal(size=(64, obs_dim)) * 30
    assert np.array_equal(actor.q_values(observations),
                          agent_actor(actors, 3).q_values(observations))
    message.tensors[0].data = message.tensors[0].data[:-1]
    with pytest.raises(WeightsRejected, match='values for shape'):
        read_weights_message(message)


def test_node_parameters_build_the_sections_strictly():
    """Flat ROS parameters become configs; unknown sections or keys and bad values fail."""
    sections = sections_from_parameters(
        {'swarm.transition_depth': 8, 'world.power_levels_w': [0.1, 0.2], 'agent_id': 3,
         'qos_overrides./x.reliability': 'reliable'},
        {'swarm': SwarmConfig, 'world': WorldConfig})
    assert sections['swarm'].transition_depth == 8
    assert sections['world'].power_levels_w == (0.1, 0.2)
    with pytest.raises(ConfigError, match="unknown parameter section 'swam'"):
        sections_from_parameters({'swam.transition_depth': 8}, {'swarm': SwarmConfig})
    with pytest.raises(ConfigError, match='unknown parameter swarm.transition_dept'):
        sections_from_parameters({'swarm.transition_dept': 8}, {'swarm': SwarmConfig})
    with pytest.raises(ConfigError, match='swarm.action_timeout_s: must be > 0'):
        sections_from_parameters({'swarm.action_timeout_s': 0.0}, {'swarm': SwarmConfig})


def test_an_action_names_the_observation_it_answers():
    """``Action.observation_tag`` holds the Observation's tag, where the simulator reads it."""
    from rclpy.serialization import deserialize_message
    from uav_common.auth import MissionKey
    from uav_common.swarm_messages import OBSERVATION_TAG
    from uav_msgs.msg import Action, Observation
    key = MissionKey(bytes(range(32)), 'mission-7')
    obs = np.zeros((2, 5), np.float32)
    observation = key.sign_serialized(observation_bytes(
        4, 1, obs, np.ones((2, 21), bool), np.zeros(2, bool), 0.4), Observation)
    assert deserialize_message(observation, Observation).tick == 4  # the tag comes first
    tag = observation[4:36]
    action = key.sign_serialized(action_bytes(4, 1, np.array([2, 3]), 0, 0.0, 'ctde', 0.4,
                                              observation_tag=tag), Action)
    assert action[OBSERVATION_TAG] == tag
    message = deserialize_message(action, Action)
    assert bytes(message.observation_tag) == tag and list(message.actions) == [2, 3]
    assert deserialize_message(action_bytes(4, 1, np.array([2]), 0, 0.0, 'ctde', 0.4),
                               Action).observation_tag.tolist() == [0] * 32
    assert action_message(4, 1, np.array([2]), 0, 0.0, 'ctde', 0.4,
                          observation_tag=tag).observation_tag.tobytes() == tag
    with pytest.raises(ValueError, match='32 bytes, got 3'):
        action_bytes(4, 1, np.array([2]), 0, 0.0, 'ctde', 0.4, observation_tag=b'abc')
