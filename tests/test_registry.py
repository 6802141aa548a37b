"""The config registry and the graph contract: one place for each section and each topic."""

import dataclasses
import re

import pytest
from uav_common import graph, registry
from uav_common.params import config_to_params, ConfigError, load_params
from uav_relay_sim.sim_node import SimNodeParameters
from workspace import REPO_ROOT, SRC

SHIPPED = {file: SRC / package / 'config' / file for file, package in registry.SHIPPED_BY.items()}


@pytest.mark.parametrize('file', sorted(SHIPPED))
def test_shipped_files_are_the_registered_defaults(file):
    """Each shipped file holds exactly its sections' defaults, key by key."""
    params = load_params(SHIPPED[file])
    sections = registry.default_sections(file)
    assert set(params) == set(sections)
    for name, config in sections.items():
        assert params[name] == config_to_params(config), name


def test_every_section_lives_in_exactly_one_file():
    """Adding a section to SECTIONS without a file (or to two files) is caught here."""
    placed = [name for names in registry.FILES.values() for name in names]
    assert sorted(placed) == sorted(registry.SECTIONS)


def test_node_sections_check_every_section_without_a_list():
    """A node reads the whole params file: unknown sections and keys fail, ROS ones pass."""
    sections = registry.node_sections({'training.num_worlds': 8, 'learner.actor_hidden': [4],
                                       'qos_overrides./x.reliability': 'reliable',
                                       'mode': 'train'})
    assert set(sections) == set(registry.SECTIONS)
    assert sections['training'].num_worlds == 8
    assert sections['learner'].actor_hidden == (4,)
    with pytest.raises(ConfigError, match="unknown parameter section 'trainig'"):
        registry.node_sections({'trainig.seed': 1})
    with pytest.raises(ConfigError, match='unknown parameter learner.gama'):
        registry.node_sections({'learner.gama': 0.9})


def test_node_parameters_are_a_dataclass_too():
    """A node's own parameters are typed and checked; a typo names itself and the node."""
    own = registry.node_parameters({'mode': 'train', 'record': True, 'world.num_uavs': 3,
                                    'use_sim_time': False}, SimNodeParameters, 'sim')
    assert own == SimNodeParameters(mode='train', record=True)
    with pytest.raises(ConfigError, match='unknown parameter sim.recrod'):
        registry.node_parameters({'recrod': True}, SimNodeParameters, 'sim')
    with pytest.raises(ConfigError, match='sim.mode: must be one of'):
        registry.node_parameters({'mode': 'fly'}, SimNodeParameters, 'sim')
    with pytest.raises(ConfigError, match='sim.record: expected true or false'):
        registry.node_parameters({'record': 'yes'}, SimNodeParameters, 'sim')


def test_one_budget_sets_the_mission_length():
    """A mission is ceil(total_env_steps / B) ticks; the swarm section no longer has one."""
    training = registry.resolve_sections([], ['training.total_env_steps=1000',
                                              'training.num_worlds=16'])['training']
    assert training.mission_ticks == 63
    names = {field.name for field in dataclasses.fields(registry.SECTIONS['swarm'])}
    assert not names & {'num_worlds', 'mission_steps', 'seed'}


def test_the_launcher_sets_the_one_budget_from_its_flags():
    """--worlds and --steps make training.num_worlds and total_env_steps; B = 1 unless told."""
    from uav_bringup.mission import mission_sections
    from uav_bringup.uav_swarm import parse_args
    default = mission_sections(parse_args(['baseline', 'safe_greedy']), 'baseline', None)
    assert (default['training'].num_worlds, default['training'].mission_ticks) == (1, 100)
    args = parse_args(['train', '--worlds', '4', '--steps', '10', '--seed', '3'])
    training = mission_sections(args, 'train', None)['training']
    assert (training.num_worlds, training.total_env_steps, training.seed) == (4, 40, 3)
    args = parse_args(['train', '--steps', '10', '--set', 'training.num_worlds=8'])
    assert mission_sections(args, 'train', None)['training'].total_env_steps == 80


def test_recorded_topics_follow_the_table_and_the_mode():
    """Per-agent topics once per UAV; the weights topic only where a trainer publishes it."""
    train = graph.recorded_topics(2, 'train')
    execute = graph.recorded_topics(2, 'execute')
    assert set(train) - set(execute) == {'/uav_0/policy', '/uav_1/policy'}
    assert train['/uav_1/observation'] == 'uav_msgs/msg/Observation'
    assert len(execute) == 4 + 2 * 2  # world_state, viz/markers, transition, metrics
    assert '/recorder/status' not in graph.recorded_topics(2)


def test_qos_profiles_come_from_the_table():
    """Both ends of a topic get the table's durability; depths per side or overridden."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    writer = graph.qos_profile('action', 'writer')
    reader = graph.qos_profile('action', 'reader')
    assert writer.durability == reader.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert writer.reliability == ReliabilityPolicy.RELIABLE
    assert (writer.depth, reader.depth) == (100, 10)
    assert graph.qos_profile('transition', 'writer', depth=7).depth == 7
    with pytest.raises(KeyError, match='no topic'):
        graph.qos_profile('transitions', 'writer')


def test_docs_topic_table_is_the_graph_contract():
    """docs/interfaces.md's topic table is exactly graph.readme_table() (generated from it)."""
    text = (REPO_ROOT / 'docs' / 'interfaces.md').read_text()
    section = text.split('## Topics', 1)[1]
    table = [line for line in section.splitlines() if line.startswith('|')]
    table = table[:len(graph.readme_table())]
    assert table == graph.readme_table(), '\n'.join(graph.readme_table())
    for name in graph.TOPICS:
        assert re.search(re.escape(name.lstrip('/')), '\n'.join(table)), name


NODE_MODULES = {'sim': SRC / 'uav_relay_sim' / 'uav_relay_sim' / 'sim_node.py',
                'agent': SRC / 'uav_agent' / 'uav_agent' / 'agent_node.py',
                'trainer': SRC / 'uav_trainer' / 'uav_trainer' / 'trainer_node.py',
                'monitor': SRC / 'uav_bringup' / 'uav_bringup' / 'monitor_node.py'}


def test_every_topic_a_node_acts_on_is_tagged_and_checked_on_its_bytes():
    """
    The contract's authenticated column is what the messages carry; no node acts on the rest.

    Every subscription of the nodes that act on messages (the recorder only records, and
    checks the tagged types) is to a type that carries ``auth_tag`` first, taken raw (the tag
    is checked on the received bytes); every untagged topic says why.
    """
    import ast
    from uav_common.bags import message_class
    for spec in graph.TOPICS.values():
        fields = list(message_class(spec.msg_type).get_fields_and_field_types())
        assert spec.authenticated == (fields[0] == 'auth_tag'), spec.name
        assert spec.authenticated or len(spec.untagged) > 20, spec.name
    untagged_types = {spec.msg_type.split('/')[-1] for spec in graph.TOPICS.values()
                      if not spec.authenticated}
    for node, path in NODE_MODULES.items():
        subscriptions = [call for call in ast.walk(ast.parse(path.read_text()))
                         if isinstance(call, ast.Call)
                         and getattr(call.func, 'attr', '') == 'create_subscription']
        assert subscriptions, node
        for call in subscriptions:
            msg_type = call.args[0].id
            assert msg_type not in untagged_types, (node, msg_type)
            fields = list(message_class(f'uav_msgs/msg/{msg_type}').get_fields_and_field_types())
            assert fields[0] == 'auth_tag', (node, msg_type)
            raw = {k.arg: k.value for k in call.keywords}.get('raw')
            assert isinstance(raw, ast.Constant) and raw.value is True, (node, msg_type)


@pytest.mark.parametrize('module, required', [
    ('uav_bringup.uav_swarm', ['baseline', 'random']),
    ('uav_trainer.uav_train', []),
    ('uav_bringup.uav_evaluate', ['--policy', 'random']),
])
def test_every_tool_takes_the_config_options_alike(module, required):
    """uav_swarm, uav_train and uav_evaluate: --scenario, --config, --set, one declaration."""
    import importlib
    args = importlib.import_module(module).parse_args(
        [*required, '--scenario', 'contested', '--config', 'a.yaml', '--config', 'b.yaml',
         '--set', 'world.num_pairs=6'])
    assert (args.scenario, [p.name for p in args.config], args.set) == (
        'contested', ['a.yaml', 'b.yaml'], ['world.num_pairs=6'])
