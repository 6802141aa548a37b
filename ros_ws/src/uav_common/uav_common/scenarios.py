"""
Named scenarios: small overlays on world.yaml, selected by name (``--scenario NAME``).

Each scenario is ``uav_relay_sim/config/scenarios/<name>.yaml`` (installed into the
package's share directory), a ROS 2 parameter file that sets a few values over the
defaults, its first comment lines saying what it tests. ``resolve_sections(...,
scenario=NAME)`` lays it over every ``--config`` file (so a full world.yaml given too does
not undo it) and under the ``--set`` overrides, so every tool that makes a world
(run_swarm.sh, uav_train, uav_evaluate, parallel_env, uav_results scenarios) selects
it the same way.
"""

import dataclasses
from pathlib import Path

from uav_common.params import ConfigError
from uav_common.world_config import load_world_config

PACKAGE = 'uav_relay_sim'
"""The package whose share directory holds ``config/scenarios``."""


def scenarios_dir():
    """Return the directory of the installed scenario files."""
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
    try:
        share = Path(get_package_share_directory(PACKAGE))
    except PackageNotFoundError:
        raise ConfigError(f'no {PACKAGE} package installed (source scripts/env.sh): '
                          'its share directory holds the scenarios') from None
    return share / 'config' / 'scenarios'


def scenario_names():
    """Return the names of every installed scenario, sorted."""
    return sorted(path.stem for path in scenarios_dir().glob('*.yaml'))


def scenario_path(name):
    """Return the file of scenario ``name``; an unknown name is a ConfigError listing all."""
    names = scenario_names()
    if not isinstance(name, str) or name not in names:
        raise ConfigError(f'unknown scenario {name!r} (known: {", ".join(names)})')
    return scenarios_dir() / f'{name}.yaml'


def scenario_description(name):
    """Return what scenario ``name`` tests: its leading comment, without the name."""
    lines = []
    for line in scenario_path(name).read_text().splitlines():
        if not line.startswith('#'):
            break
        lines.append(line.lstrip('#').strip())
    return ' '.join(lines).removeprefix(f'{name}:').strip()


LEARNER_FIELDS = ('obs_num_users', 'obs_order', 'obs_mode', 'obs_num_uavs', 'obs_relayed',
                  'obs_pair_order', 'credit', 'ideal_spacing_m', 'w_thr', 'w_coop', 'w_col',
                  'w_fly', 'alpha_thr', 'alpha_assign', 'alpha_col', 'kernel')
"""World fields that shape what a learner sees and is rewarded for, not the world itself."""


def trained_layer(trained_world, scenario):
    """
    Return the layer a trained policy flies over: ``{'world': ...}`` for ``resolve_sections``.

    With no scenario named it is the whole world the policy was trained in (it flies where
    it was trained); with one, only the learner's view of it (``LEARNER_FIELDS``: the
    observation layout and rewards the actors were made for), so that the named scenario
    is laid over the defaults, not over another scenario's world.
    """
    if scenario is None:
        return {'world': dict(trained_world)}
    return {'world': {k: v for k, v in trained_world.items() if k in LEARNER_FIELDS}}


def identify_scenario(world_config):
    """
    Return the name of the scenario whose world ``world_config`` is, or ``'custom'``.

    A world is scenario S's when every field but the learner's view (``LEARNER_FIELDS``:
    the observation layout, the credit and reward weights, the kernel) equals S laid over
    the defaults: a policy file records its world, not a name, so this is how a model says
    where it was trained (the released one's observation layout is its own, its world the
    paper's).
    """
    world = _physical(world_config)
    for name in scenario_names():
        if _physical(load_world_config(scenario_path(name))) == world:
            return name
    return 'custom'


def _physical(world_config):
    """Return ``world_config``'s fields outside the learner's view, as a dict."""
    return {f.name: getattr(world_config, f.name) for f in dataclasses.fields(world_config)
            if f.name not in LEARNER_FIELDS}


def model_misfit(num_agents, obs_dim, num_actions, world_config):
    """
    Return what keeps a model of these sizes from flying ``world_config``, or None.

    :return: e.g. ``'UAVs: 5 in the model, 10 in the world; observation size: 41 in the
        model, 81 in the world'``; None when every size agrees.
    """
    sizes = (('UAVs', num_agents, world_config.num_uavs),
             ('observation size', obs_dim, world_config.obs_dim),
             ('actions', num_actions, world_config.num_actions))
    differ = [f'{name}: {model} in the model, {world} in the world'
              for name, model, world in sizes if model != world]
    return '; '.join(differ) or None
