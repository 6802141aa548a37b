"""
Named scenarios: small overlays on world.yaml, selected by name (``--scenario NAME``).

Each scenario is ``uav_relay_sim/config/scenarios/<name>.yaml`` (installed into the
package's share directory), a ROS 2 parameter file that sets a few values over the
defaults, its first comment lines saying what it tests. ``resolve_sections(...,
scenario=NAME)`` lays it over every ``--config`` file (so a full world.yaml given too does
not undo it) and under the ``--set`` overrides, so every tool that makes a world
(run_swarm.sh, uav_train, uav_evaluate, parallel_env, scripts/scenario_table.py) selects
it the same way.
"""

from pathlib import Path

from uav_common.params import ConfigError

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
