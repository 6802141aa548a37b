"""
The swarm's messages as numpy arrays: building them and checking them on receipt.

Every batched array travels flat, row-major, with its dimensions in the message (see the
``.msg`` files of ``uav_msgs``); flags travel as uint8 0/1. Builders copy arrays in one
``array.array`` conversion (no per-element Python loop); readers check lengths, ranges,
flags and finiteness and raise ``MessageError`` naming the message and the field, so a
node can log it and drop the message instead of acting on garbage. Pure: numpy and the
generated message classes.
"""

import array
import math
import struct

from geometry_msgs.msg import Point
import numpy as np
from uav_common import cdr
from uav_common.reward_terms import GLOBAL_TERMS, INDIVIDUAL_TERMS
from uav_msgs.msg import Action, Metric, Metrics, Observation, Transition, WorldState

_TYPECODES = {np.float32: 'f', np.float64: 'd', np.uint8: 'B', np.uint32: 'I',
              np.uint64: 'Q'}


class MessageError(ValueError):
    """A received message does not have the shape or values its header promises."""


def flat(values, dtype):
    """Return ``values`` flattened into an ``array.array`` of ``dtype`` (for a msg field)."""
    dtype = np.dtype(dtype).type
    return array.array(_TYPECODES[dtype], np.ascontiguousarray(values, dtype=dtype).tobytes())


def bools(values):
    """Return booleans flattened into 0/1 bytes (the uint8[] flag fields)."""
    return flat(np.asarray(values, dtype=bool), np.uint8)


def read(message, field, dtype, shape):
    """
    Return ``message.<field>`` as an array of ``shape``, checking its length.

    ``message`` is an rclpy message (array.array fields) or ``cdr.decode``'s reading of one
    (numpy fields).

    :raises MessageError: if the field has the wrong number of elements or (for floats)
        non-finite values.
    """
    raw = getattr(message, field)
    if dtype is bool:  # flags: uint8 0/1 on the wire (a list of bools from an older bag)
        values = _as_array(raw, np.uint8) if not isinstance(raw, list) else np.array(
            raw, dtype=np.uint8)
        if values.size and values.max() > 1:
            raise MessageError(f'{type(message).__name__}.{field}: a flag of {values.max()}, '
                               f'expected 0 or 1')
        values = values.view(bool)
    else:
        values = _as_array(raw, dtype)
    expected = math.prod(shape)
    if values.size != expected:
        raise MessageError(f'{type(message).__name__}.{field}: {values.size} values, '
                           f'expected {expected} for shape {tuple(shape)}')
    if values.dtype.kind == 'f' and not np.isfinite(values).all():
        raise MessageError(f'{type(message).__name__}.{field}: non-finite values')
    return values.reshape(shape)


def _as_array(raw, dtype):
    """Return a message field (array.array, bytes or a numpy array) as a numpy array."""
    if isinstance(raw, np.ndarray) and raw.dtype == dtype:
        return raw
    return np.frombuffer(raw, dtype=dtype) if len(raw) else np.zeros(0, dtype)


def stamp(header, sim_time_s):
    """Set a std_msgs/Header stamp to the simulated time ``sim_time_s``."""
    seconds = int(sim_time_s)
    header.stamp.sec = seconds
    header.stamp.nanosec = int(round((sim_time_s - seconds) * 1e9))


# ------------------------------------------------------------------------ observations
def observation_message(tick, agent_id, observations, action_mask, episode_start, sim_time_s):
    """
    Build agent ``agent_id``'s Observation of one tick.

    :param observations: ``(B, obs_dim)`` float32 o_i for every world.
    :param action_mask: ``(B, num_actions)`` bool.
    :param episode_start: ``(B,)`` bool, True where a world's episode starts at this tick.
    """
    message = Observation()
    stamp(message.header, sim_time_s)
    message.tick = int(tick)
    message.agent_id = int(agent_id)
    message.num_worlds, message.obs_dim = observations.shape
    message.num_actions = action_mask.shape[1]
    message.observation = flat(observations, np.float32)
    message.action_mask = bools(action_mask)
    message.episode_start = bools(episode_start)
    return message


_OBSERVATION_HEAD = struct.Struct('<Q4I')  # tick, agent_id, num_worlds, obs_dim, num_actions
_EMPTY_FRAME = cdr.string('')
_NO_TAG = bytes(32)  # an auth_tag, all zero: MissionKey.sign_serialized sets it
OBSERVATION_TAG = slice(36, 68)
"""Where ``Action.observation_tag`` lies in an Action's CDR bytes (after its auth_tag)."""


def observation_bytes(tick, agent_id, observations, action_mask, episode_start, sim_time_s):
    """
    Return ``observation_message(...)`` of the same arguments, serialized (CDR bytes).

    The simulator publishes these every tick for every UAV: written from the arrays
    directly, they skip building the message in Python and rclpy's conversion of it. Its
    tag is zero (unsigned): ``MissionKey.sign_serialized`` sets it.
    """
    buffer = bytearray(cdr.ENCAPSULATION)
    buffer += _NO_TAG
    buffer += cdr.stamp(sim_time_s)
    buffer += _EMPTY_FRAME
    cdr.pad(buffer, 8)
    b, obs_dim = observations.shape
    buffer += _OBSERVATION_HEAD.pack(int(tick), int(agent_id), b, obs_dim, action_mask.shape[1])
    cdr.sequence(buffer, np.ascontiguousarray(observations, '<f4'))
    for flags in (action_mask, episode_start):
        cdr.sequence(buffer, np.ascontiguousarray(flags, bool).view(np.uint8))
    return bytes(buffer)


def read_observation(message, agent_id, obs_dim, num_actions):
    """
    Return ``(observations (B, obs_dim), action_mask (B, A))`` of an Observation.

    :raises MessageError: if it is for another agent, has other dimensions than this
        agent's network, a wrong length, NaN, or a row of the mask with nothing allowed.
    """
    if message.agent_id != agent_id:
        raise MessageError(f'Observation for agent {message.agent_id} on agent {agent_id}')
    if (message.obs_dim, message.num_actions) != (obs_dim, num_actions):
        raise MessageError(f'Observation of {message.obs_dim} values and {message.num_actions} '
                           f'actions; this agent expects {obs_dim} and {num_actions}')
    b = message.num_worlds
    observations = read(message, 'observation', np.float32, (b, obs_dim))
    mask = read(message, 'action_mask', bool, (b, num_actions))
    if b and not mask.any(axis=1).all():
        raise MessageError('Observation.action_mask: a world allows no action')
    return observations, mask


# ----------------------------------------------------------------------------- actions
def action_message(tick, agent_id, actions, policy_version, epsilon, policy_name, sim_time_s,
                   dropped_messages=0, observation_tag=_NO_TAG):
    """
    Build agent ``agent_id``'s Action of one tick: ``actions`` is ``(B,)`` ints.

    :param observation_tag: the 32-byte ``auth_tag`` of the Observation it answers.
    """
    message = Action()
    message.observation_tag = np.frombuffer(bytes(observation_tag), np.uint8)
    stamp(message.header, sim_time_s)
    message.tick = int(tick)
    message.agent_id = int(agent_id)
    message.actions = flat(actions, np.uint8)
    message.policy_version = int(policy_version)
    message.epsilon = float(epsilon)
    message.policy_name = policy_name
    message.dropped_messages = int(dropped_messages)
    return message


_ACTION_HEAD = struct.Struct('<QI')  # tick, agent_id (after the header's padding to 8)
_ACTION_TAIL = struct.Struct('<Qf')  # policy_version, epsilon (after padding to 8)


def action_bytes(tick, agent_id, actions, policy_version, epsilon, policy_name, sim_time_s,
                 dropped_messages=0, observation_tag=_NO_TAG):
    """
    Return ``action_message(...)`` of the same arguments, serialized (CDR bytes).

    Every agent sends one each tick: written from the array directly, it skips building
    the message in Python and rclpy's conversion of it. Its tag is zero (unsigned).

    :raises ValueError: for an action outside ``[0, 255]`` (``uint8[]`` on the wire).
    """
    values = np.asarray(actions)
    if values.size and (values.min() < 0 or values.max() > 255):
        raise ValueError(f'actions must fit uint8, got {values.min()} .. {values.max()}')
    if len(observation_tag) != 32:
        raise ValueError(f'an observation tag has 32 bytes, got {len(observation_tag)}')
    buffer = bytearray(cdr.ENCAPSULATION)
    buffer += _NO_TAG
    buffer += observation_tag
    buffer += cdr.stamp(sim_time_s)
    buffer += _EMPTY_FRAME
    cdr.pad(buffer, 8)
    buffer += _ACTION_HEAD.pack(int(tick), int(agent_id))
    cdr.sequence(buffer, np.ascontiguousarray(values, np.uint8))
    cdr.pad(buffer, 8)
    buffer += _ACTION_TAIL.pack(int(policy_version), float(epsilon))
    buffer += cdr.string(policy_name)
    cdr.pad(buffer, 4)
    buffer += struct.pack('<I', int(dropped_messages))
    return bytes(buffer)


def read_action(message, num_worlds, num_actions):
    """
    Return the ``(B,)`` int64 actions of an Action.

    :raises MessageError: for a wrong length or an action outside ``[0, num_actions)``.
    """
    actions = read(message, 'actions', np.uint8, (num_worlds,)).astype(np.int64)
    if actions.size and actions.max() >= num_actions:
        raise MessageError(f'Action of agent {message.agent_id}: action {actions.max()} is '
                           f'outside [0, {num_actions})')
    return actions


# ------------------------------------------------------------------------- world state
WORLD_ARRAYS = (('uav_positions', 'uav', 3), ('uav_energy', 'uav', 0),
                ('uav_tau_stay', 'uav', 0), ('uav_tx_power', 'uav', 0),
                ('source_positions', 'pair', 3), ('destination_positions', 'pair', 3))


def world_state_message(tick, snapshot, jammer_power_w, sim_time_s):
    """Build the WorldState of one tick from ``RelayWorld.snapshot()``."""
    message = WorldState()
    stamp(message.header, sim_time_s)
    message.header.frame_id = 'world'
    message.tick = int(tick)
    b, n, _ = snapshot['uav_positions'].shape
    message.num_worlds, message.num_uavs = b, n
    message.num_pairs = snapshot['source_positions'].shape[1]
    jammers = snapshot['jammer_positions']
    message.num_jammers = len(jammers)
    message.episode_step = flat(snapshot['episode_step'], np.uint32)
    for field, _, _ in WORLD_ARRAYS:
        setattr(message, field, flat(snapshot[field], np.float64))
    message.jammer_positions = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in jammers]
    message.jammer_power = flat(np.full(len(jammers), jammer_power_w), np.float32)
    return message


def read_world_state(message):
    """Return a WorldState as a snapshot dict (the keys of ``RelayWorld.snapshot()``)."""
    b, n, c = message.num_worlds, message.num_uavs, message.num_pairs
    counts = {'uav': n, 'pair': c}
    snapshot = {'episode_step': read(message, 'episode_step', np.uint32, (b,))}
    for field, kind, last in WORLD_ARRAYS:
        shape = (b, counts[kind], last) if last else (b, counts[kind])
        snapshot[field] = read(message, field, np.float64, shape)
    snapshot['jammer_positions'] = np.array([[p.x, p.y, p.z] for p in message.jammer_positions],
                                            dtype=float).reshape(-1, 3)
    return snapshot


# ------------------------------------------------------------------------- transitions
TRANSITION_FIELDS = {
    # field: (dtype, shape in terms of B, N, S, O, A; G and I: the reward terms of R and r_i)
    'state': (np.float32, 'BS'), 'observations': (np.float32, 'BNO'),
    'actions': (np.uint8, 'BN'), 'global_reward': (np.float32, 'B'),
    'individual_rewards': (np.float32, 'BN'), 'global_terms': (np.float32, 'BG'),
    'individual_terms': (np.float32, 'BNI'), 'next_state': (np.float32, 'BS'),
    'next_observations': (np.float32, 'BNO'), 'next_action_mask': (bool, 'BNA'),
    'terminated': (bool, 'B'), 'truncated': (bool, 'B'), 'policy_versions': (np.uint64, 'N'),
}


def transition_message(tick, batch, sim_time_s):
    """
    Build the Transition of one tick.

    :param batch: dict of the TRANSITION_FIELDS arrays, batch-first (``actions`` as applied
        after the safety mask).
    """
    message = Transition()
    stamp(message.header, sim_time_s)
    message.tick = int(tick)
    b, n, o = batch['observations'].shape
    message.num_worlds, message.num_agents, message.obs_dim = b, n, o
    message.state_dim = batch['state'].shape[1]
    message.num_actions = batch['next_action_mask'].shape[2]
    for field, (dtype, _) in TRANSITION_FIELDS.items():
        value = batch[field]
        setattr(message, field, bools(value) if dtype is bool else flat(value, dtype))
    return message


def read_transition(message, num_agents, state_dim, obs_dim, num_actions):
    """
    Return the arrays of a Transition, checked against the trainer's dimensions.

    :raises MessageError: for other dimensions, a wrong length, NaN or an action out of range.
    """
    dims = (message.num_agents, message.state_dim, message.obs_dim, message.num_actions)
    if dims != (num_agents, state_dim, obs_dim, num_actions):
        raise MessageError(f'Transition of (agents, state, obs, actions) = {dims}, expected '
                           f'{(num_agents, state_dim, obs_dim, num_actions)}')
    sizes = {'B': message.num_worlds, 'N': num_agents, 'S': state_dim, 'O': obs_dim,
             'A': num_actions, 'G': len(GLOBAL_TERMS), 'I': len(INDIVIDUAL_TERMS)}
    batch = {field: read(message, field, dtype, tuple(sizes[d] for d in dims))
             for field, (dtype, dims) in TRANSITION_FIELDS.items()}
    if batch['actions'].size and batch['actions'].max() >= num_actions:
        raise MessageError(f'Transition.actions: {batch["actions"].max()} is outside '
                           f'[0, {num_actions})')
    return batch


# ----------------------------------------------------------------------------- metrics
def metrics_message(source, tick, env_steps, values, sim_time_s):
    """Build a Metrics message from ``{namespaced key: number}``."""
    message = Metrics()
    stamp(message.header, sim_time_s)
    message.source = source
    message.tick = int(tick)
    message.env_steps = int(env_steps)
    message.metrics = [Metric(key=k, value=float(v)) for k, v in values.items()]
    return message


METRIC_SOURCES = ('sim', 'trainer', 'recorder')
"""The nodes that publish Metrics."""


def read_metrics(message):
    """
    Return ``{key: value}`` of a Metrics message.

    :raises MessageError: for an unknown source or a non-finite value (nodes leave out
        what they cannot report yet rather than send NaN).
    """
    if message.source not in METRIC_SOURCES:
        raise MessageError(f'Metrics from unknown source {message.source!r}')
    values = {m.key: m.value for m in message.metrics}
    bad = sorted(k for k, v in values.items() if not np.isfinite(v))
    if bad:
        raise MessageError(f'Metrics from {message.source}: non-finite {", ".join(bad[:3])}')
    return values
