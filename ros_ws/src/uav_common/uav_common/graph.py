"""
The graph contract: every topic of the swarm, its type, QoS, who records it, if it is tagged.

One table (``TOPICS``) that the nodes, the recorder, ``uav_bag`` and the README's topic
table come from (a test checks the README against it). Names are relative: a per-agent
topic ``observation`` is ``/uav_<i>/observation`` in the graph, and an agent node, started
in namespace ``uav_<i>``, uses the relative name itself.

QoS: every topic is reliable and keep_last; the table gives its durability and the history
depth of each side. Reliable keep_last writers drop what a slow reader has not acknowledged
once their history is full, so the simulator's writers keep 100 ticks of slack for a
recorder descheduled for a moment.

Authentication: every topic a node acts on carries the mission's tag (``uav_common.auth``)
and its readers check it on the received bytes; a topic without one says why
(``Topic.untagged``), and a test checks that no node subscribes to it.
"""

import dataclasses

MODES = ('train', 'execute', 'baseline')


@dataclasses.dataclass(frozen=True)
class Topic:
    """One topic of the graph."""

    name: str
    """Relative name; per-agent topics live under ``uav_<i>/``."""
    msg_type: str
    """ROS type, ``pkg/msg/Name``."""
    per_agent: bool
    """One topic per UAV (``/uav_<i>/<name>``) rather than one for the swarm."""
    writer_depth: int
    """History depth of the publisher (keep_last)."""
    reader_depth: int
    """History depth of a subscriber (keep_last)."""
    transient_local: bool
    """Durability: transient_local (late joiners get the history) or volatile."""
    recorded: bool
    """Recorded by default (``--record``): what offline training and replay need."""
    modes: tuple = MODES
    """Mission modes in which the topic has a publisher."""
    flow: str = ''
    """Who publishes and who reads it, and what it carries (the README's table)."""
    untagged: str = ''
    """Why the topic's messages carry no mission tag ('' = they do: ``auth_tag`` first,
    checked by every node that acts on them). No node acts on an untagged topic."""

    @property
    def authenticated(self):
        """Say whether every message carries the mission's tag (``uav_common.auth``)."""
        return not self.untagged


TOPICS = {topic.name: topic for topic in (
    Topic('observation', 'uav_msgs/msg/Observation', True, 100, 10, False, True,
          flow='sim → agent i: tick, o_i for each of B worlds, action mask'),
    # Transient-local at both ends: the simulator seeing an agent's writer does not mean
    # that writer sees its reader yet (DDS matching is not symmetric), and a tick-0 action
    # sent before it does would be lost to a volatile reader. Late ones are dropped.
    Topic('action', 'uav_msgs/msg/Action', True, 100, 10, True, True,
          flow='agent i → sim: tick, action per world, policy version'),
    # Readers keep 10: with 1, a burst of forged weights from a stranger on the domain (each
    # dropped for its tag) evicted the trainer's weights before the agent took them, and an
    # agent in train mode waited for its first weights (tests/test_faults.py's garbage test).
    Topic('policy', 'uav_msgs/msg/PolicyWeights', True, 1, 10, True, True, ('train',),
          flow='trainer → agent i: named float32 `Tensor`s, version, digest'),
    Topic('world_state', 'uav_msgs/msg/WorldState', False, 100, 10, False, True,
          flow='sim → recorder, heuristic agents: UAVs, ground users, jammers'),
    Topic('viz/markers', 'visualization_msgs/msg/MarkerArray', False, 100, 10, False, True,
          flow='sim → Foxglove/RViz, recorder: world `viz_world` drawn (only while read)',
          untagged='a stock type (no tag field), drawn by Foxglove/RViz and recorded for '
                   'display; no node acts on it'),
    # The writer's depth is swarm.transition_depth (ticks a slow trainer may lag).
    Topic('transition', 'uav_msgs/msg/Transition', False, 1000, 1000, False, True,
          flow="sim → trainer, recorder: (s, {o_i}, {a_i}, R terms, r_i terms, s', done)"),
    Topic('metrics', 'uav_msgs/msg/Metrics', False, 50, 50, False, True,
          flow='sim, trainer → monitor, recorder: namespaced scalar metrics'),
    # Depth 1 at both ends: only the newest report matters; the simulator paces on it.
    Topic('trainer/progress', 'uav_msgs/msg/Metrics', False, 1, 1, False, False, ('train',),
          flow='trainer → sim: the last tick learned from, updates owed (the sim paces on it)'),
    Topic('recorder/status', 'uav_msgs/msg/Metrics', False, 10, 10, False, False,
          flow='recorder → sim: topics matched, messages written'),
    Topic('/clock', 'rosgraph_msgs/msg/Clock', False, 10, 10, False, False,
          flow='sim → anyone with use_sim_time: the simulated time of each tick',
          untagged='a stock type (no tag field); no node of the swarm reads it'),
)}


def topic(name):
    """Return the Topic called ``name`` (a KeyError names the known ones)."""
    try:
        return TOPICS[name]
    except KeyError:
        raise KeyError(f'no topic {name!r} in the graph contract '
                       f'(known: {", ".join(TOPICS)})') from None


def full_name(name, agent=None):
    """Return the absolute name of topic ``name`` (of UAV ``agent`` if it is per-agent)."""
    spec = topic(name)
    if spec.per_agent:
        if agent is None:
            raise ValueError(f'topic {name!r} is per agent: give the agent')
        return f'/uav_{agent}/{name}'
    return name if name.startswith('/') else '/' + name


def qos_profile(name, side, depth=None):
    """
    Return the rclpy QoSProfile of one side of topic ``name``.

    :param side: 'writer' or 'reader'.
    :param depth: history depth to use instead of the table's (e.g. swarm.transition_depth).
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    spec = topic(name)
    if side not in ('writer', 'reader'):
        raise ValueError(f"side must be 'writer' or 'reader', got {side!r}")
    if depth is None:
        depth = spec.writer_depth if side == 'writer' else spec.reader_depth
    durability = (DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                  else DurabilityPolicy.VOLATILE)
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=durability, history=HistoryPolicy.KEEP_LAST)


def recorded_topics(num_uavs, mode=None):
    """
    Return ``{absolute name: type}`` recorded by default for a swarm of ``num_uavs``.

    :param mode: only the topics with a publisher in this mission mode (None: all).
    """
    topics = {}
    for spec in TOPICS.values():
        if not spec.recorded or (mode is not None and mode not in spec.modes):
            continue
        agents = range(num_uavs) if spec.per_agent else (None,)
        topics.update({full_name(spec.name, agent): spec.msg_type for agent in agents})
    return topics


def readme_table():
    """Return the Markdown table of the graph (the README's 'Topics' table), as lines."""
    lines = ['| topic | message | QoS (depth: writer/reader) | recorded | authenticated '
             '| from → to |', '|---|---|---|---|---|---|']
    for spec in TOPICS.values():
        name = f'/uav_<i>/{spec.name}' if spec.per_agent else full_name(spec.name)
        durability = 'transient_local' if spec.transient_local else 'volatile'
        modes = '' if spec.modes == MODES else f' ({", ".join(spec.modes)} only)'
        lines.append(f'| `{name}` | `{spec.msg_type.split("/")[-1]}` | reliable, {durability}, '
                     f'{spec.writer_depth}/{spec.reader_depth} | '
                     f'{"yes" if spec.recorded else "no"} | '
                     f'{"yes" if spec.authenticated else "no: " + spec.untagged} | '
                     f'{spec.flow}{modes} |')
    return lines
