"""
The default parameter sections of the world, and the tool that writes config/world.yaml.

    python -m uav_relay_sim.default_config ros_ws/src/uav_relay_sim/config/world.yaml

The shipped YAML is generated from the dataclass defaults (a test checks they agree), so
the file and the code cannot drift apart.
"""

import sys

from uav_common import registry
from uav_common.params import write_defaults_main

HEADER = """The world of uav-relay-marl: every node and offline tool reads this file.
Values marked *paper* are fixed by the paper; all others are our choices (see README).
Regenerate from the dataclass defaults: python -m uav_relay_sim.default_config"""


def default_sections():
    """Return ``{section: default config}`` for every section of config/world.yaml."""
    return registry.default_sections('world.yaml')


def main(argv=None):
    """Write the default parameter file to the path given."""
    return write_defaults_main(__doc__.strip().splitlines()[0], default_sections(), HEADER,
                               argv)


if __name__ == '__main__':
    sys.exit(main())
