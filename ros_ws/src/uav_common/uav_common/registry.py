"""
The config registry: every parameter section registered once.

Every node and tool resolves its config through it. A section is a name and a frozen
dataclass (``world`` -> ``WorldConfig``); each belongs to one shipped parameter file,
generated from the defaults, in the package that owns it (``FILES``). Offline tools merge files
and ``--set`` overrides with ``resolve_sections``; a node started with ``--params-file``
reads its flat ROS parameters with ``node_sections`` (every section checked, so a typo
fails in whichever node reads it first) and its own, non-dotted parameters with
``node_parameters`` into a dataclass of its own. Adding a section is one line here.
"""

from pathlib import Path

from uav_common.baseline_config import BaselineConfig
from uav_common.curriculum_config import CurriculumConfig
from uav_common.learner_config import LearnerConfig
from uav_common.params import (build_config, ConfigError, load_params,
                               sections_from_parameters)
from uav_common.swarm_config import SwarmConfig
from uav_common.train_config import TrainConfig
from uav_common.world_config import WorldConfig
import yaml

SECTIONS = {'world': WorldConfig, 'baselines': BaselineConfig, 'curriculum': CurriculumConfig,
            'swarm': SwarmConfig, 'learner': LearnerConfig, 'training': TrainConfig}
"""Every parameter section: name -> config dataclass."""
FILES = {'world.yaml': ('world',), 'baselines.yaml': ('baselines',),
         'train.yaml': ('learner', 'training', 'curriculum'), 'swarm.yaml': ('swarm',)}
"""The shipped parameter files (``<package>/config/``) and the sections each holds."""
SHIPPED_BY = {'world.yaml': 'uav_relay_sim', 'baselines.yaml': 'uav_agent',
              'train.yaml': 'uav_trainer', 'swarm.yaml': 'uav_bringup'}
"""The package that ships each file: the one whose code reads the sections (the world,
the heuristics, the learner and its curriculum, the launched graph)."""
ROS_PREFIXES = ('qos_overrides', 'use_sim_time', 'start_type_description_service')
"""Parameters that belong to ROS itself, not to a section."""


def default_sections(file=None):
    """Return ``{section: default config}`` of every section, or of one file's."""
    names = FILES[file] if file is not None else SECTIONS
    return {name: SECTIONS[name]() for name in names}


def parse_override(item):
    """Return ``(section, key, value)`` of a ``section.key=value`` override (YAML value)."""
    key, sep, text = item.partition('=')
    section, dot, field = key.partition('.')
    if not sep or not dot or section not in SECTIONS:
        raise ConfigError(f'--set {item!r}: expected section.key=value with a section of '
                          f'{", ".join(SECTIONS)}')
    value = yaml.safe_load(text)
    if isinstance(value, float) and value.is_integer() and 'e' in text.lower():
        value = int(value)  # 1.2e6 for an integer field
    return section, field, value


def add_config_arguments(parser, example='world.num_uavs=3'):
    """
    Declare ``--scenario``, ``--config`` and ``--set`` on an argparse parser.

    Every tool that resolves sections (``uav_swarm``, ``uav_train``, ``uav_evaluate``)
    takes them alike; pass ``args.config``, ``args.set`` and ``args.scenario`` on to
    ``resolve_sections``.

    :param example: a ``section.key=value`` for the help of ``--set``.
    """
    parser.add_argument('--scenario', help='a named world (config/scenarios/NAME.yaml of '
                        'uav_relay_sim; over --config files, under --set), e.g. contested')
    parser.add_argument('--config', type=Path, action='append', default=[],
                        help='ROS 2 parameter YAML (repeatable; later files win)')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE',
                        help=f'override one value, e.g. {example}')


def resolve_sections(config_paths, overrides=(), scenario=None, base=None):
    """
    Merge parameter files (in order) and ``section.key=value`` overrides into configs.

    Layers, later ones winning: the defaults, ``base``, the files, the named scenario, the
    overrides.

    :param scenario: a scenario name (``uav_common.scenarios``), or None.
    :param base: ``{section: {key: value}}`` under everything else, e.g. the world a
        policy was trained in.
    :return: ``{section: config}`` for every registered section.
    :raises ConfigError: naming the file or key that is wrong (or the unknown scenario).
    """
    values = {name: {} for name in SECTIONS}
    for section, content in (base or {}).items():
        values[section].update(content)
    if scenario is not None:  # named on the command line: over the files, under --set
        from uav_common.scenarios import scenario_path
        config_paths = [*config_paths, scenario_path(scenario)]
    for path in config_paths:
        for section, content in load_params(path).items():
            if section not in SECTIONS:
                raise ConfigError(f'{path}: unknown section {section!r} '
                                  f'(known: {", ".join(SECTIONS)})')
            if not isinstance(content, dict):
                raise ConfigError(f'{path}: section {section} must be a mapping')
            values[section].update(content)
    for item in overrides:
        section, field, value = parse_override(item)
        values[section][field] = value
    return {name: build_config(cls, values[name], name) for name, cls in SECTIONS.items()}


def node_sections(parameters):
    """
    Build every section from a node's flat ROS parameters (``'world.num_uavs': 5``).

    A node started with ``--params-file`` holds every ``section.key`` of that file as a
    parameter; they are checked as strictly as ``resolve_sections`` checks a file. A node
    uses the sections it needs and ignores the others, without listing them.

    :param parameters: ``Node.get_parameters_by_prefix('')`` (name -> rclpy Parameter).
    :raises ConfigError: for an unknown section or key, a wrong type or a bad value.
    """
    return sections_from_parameters(parameters, SECTIONS, ROS_PREFIXES)


def node_parameters(parameters, cls, node):
    """
    Build a node's own parameters (the non-dotted ones, ``-p mode:=train``) into ``cls``.

    :param cls: the node's frozen parameter dataclass (every field with a default).
    :param node: the node's name, for error messages.
    :raises ConfigError: for an unknown parameter, a wrong type or a bad value.
    """
    own = {}
    for name, value in parameters.items():
        if '.' in name or name in ROS_PREFIXES:
            continue
        value = getattr(value, 'value', value)
        if not isinstance(value, (str, bytes)) and hasattr(value, '__len__'):
            value = list(value)
        own[name] = value
    return build_config(cls, own, node)
