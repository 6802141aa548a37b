"""
The default learner and training sections, and the tool that writes config/train.yaml.

    python -m uav_trainer.default_config ros_ws/src/uav_trainer/config/train.yaml
"""

import sys

from uav_common import registry
from uav_common.params import write_defaults_main

HEADER = """Training of uav-relay-marl (uav_train, trainer_node); pairs with the world.yaml.
Values marked *paper* are the paper's (Table I); the others are our choices.
Regenerate from the dataclass defaults: python -m uav_trainer.default_config"""


def default_sections():
    """Return ``{section: default config}`` for every section of config/train.yaml."""
    return registry.default_sections('train.yaml')


def main(argv=None):
    """Write the default parameter file to the path given."""
    return write_defaults_main(__doc__.strip().splitlines()[0], default_sections(), HEADER,
                               argv)


if __name__ == '__main__':
    sys.exit(main())
