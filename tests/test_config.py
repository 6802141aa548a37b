"""
Config files: documented fields, round trips, and bad values that name the key.

(That the shipped YAML files are the dataclass defaults is in test_registry.py.)
"""

import dataclasses

import pytest
from uav_common.params import build_config, ConfigError, dump_params, field_docs
from uav_common.registry import default_sections
from uav_common.world_config import load_world_config, WorldConfig


def test_every_field_is_documented():
    """Each config field has a docstring (it becomes the YAML comment and the param help)."""
    for name, config in default_sections().items():
        docs = field_docs(type(config))
        assert all(docs.values()), f'{name}: undocumented {[k for k, v in docs.items() if not v]}'


def test_round_trip_through_yaml(tmp_path):
    """dump_params then load gives the same config, also for changed values."""
    changed = dataclasses.replace(WorldConfig(), num_uavs=3, jammer_positions_m=(1.0, 2.0, 3.0))
    path = tmp_path / 'params.yaml'
    dump_params({'world': changed}, path)
    assert load_world_config(path) == changed


def test_node_block_overrides_the_shared_block(tmp_path):
    """ROS semantics: /** first, then the node's own block."""
    path = tmp_path / 'params.yaml'
    path.write_text('/**:\n  ros__parameters:\n    world: {num_uavs: 4, num_pairs: 3}\n'
                    'sim_node:\n  ros__parameters:\n    world: {num_uavs: 2}\n')
    assert load_world_config(path).num_uavs == 4
    node = load_world_config(path, node_name='sim_node')
    assert (node.num_uavs, node.num_pairs) == (2, 3)


@pytest.mark.parametrize('values, message', [
    ({'num_uav': 3}, 'unknown parameter world.num_uav'),
    ({'num_uavs': 2.5}, 'world.num_uavs: expected an integer'),
    ({'num_uavs': True}, 'world.num_uavs: expected an integer'),
    ({'area_size_m': 'big'}, 'world.area_size_m: expected a number'),
    ({'area_size_m': float('nan')}, 'world.area_size_m: expected a finite number'),
    ({'safety_mask': 1}, 'world.safety_mask: expected true or false'),
    ({'power_levels_w': 0.1}, 'world.power_levels_w: expected a list'),
    ({'altitude_min_m': 40.0}, 'world.altitude_max_m: altitude range upside down'),
    ({'jammer_positions_m': [500.0, 2.0, 1.5]}, 'world.jammer_positions_m: jammer 0'),
    ({'jammer_positions_m': [2.0, 2.0]}, 'world.jammer_positions_m: needs (x, y, z)'),
    ({'user_height_m': 20.0}, 'world.user_height_m'),
    ({'num_pairs': 0}, 'world.num_pairs: must be >= 1'),
    ({'noise_power_w': -1.0}, 'world.noise_power_w: must be > 0'),
    ({'power_levels_w': [0.25, 0.05]}, 'world.power_levels_w: levels must be in increasing'),
    ({'obs_num_users': 11}, 'world.obs_num_users'),
    ({'risk_distance_m': 4.0}, 'world.risk_distance_m'),
])
def test_bad_world_values_name_the_key(values, message):
    """Unknown keys, wrong types, out-of-range values: a ConfigError naming the key."""
    with pytest.raises(ConfigError) as error:
        build_config(WorldConfig, values, 'world')
    assert message in str(error.value)


@pytest.mark.parametrize('text, message', [
    ('world: {num_uavs: 3}\n', 'must hold only "ros__parameters"'),
    ('- 1\n- 2\n', 'expected node blocks'),
    ('/**:\n  ros__parameters:\n    world: [1, 2]\n', 'world: expected a mapping'),
    ('/**:\n  ros__parameters: {world: {num_uavs: 3}\n', 'cannot read parameters'),
])
def test_malformed_files_name_the_file(tmp_path, text, message):
    """A malformed YAML file is a ConfigError that names the file (or the section)."""
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError) as error:
        load_world_config(path)
    assert message in str(error.value)
    if 'world:' not in message:
        assert str(path) in str(error.value)
