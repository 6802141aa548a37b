"""
Write a shipped parameter file from its sections' dataclass defaults.

    python -m uav_common.default_config world.yaml ros_ws/src/uav_relay_sim/config/world.yaml
    python -m uav_common.default_config baselines.yaml ros_ws/src/uav_agent/config/baselines.yaml
    python -m uav_common.default_config train.yaml ros_ws/src/uav_trainer/config/train.yaml
    python -m uav_common.default_config swarm.yaml ros_ws/src/uav_bringup/config/swarm.yaml

The shipped YAML files are generated from the defaults (a test checks they agree), so the
files and the code cannot drift apart; which sections each file holds is the registry's.
"""

import argparse
import sys

from uav_common import registry
from uav_common.params import dump_params

HEADERS = {
    'world.yaml': """The world of uav-relay-marl: every node and offline tool reads this file.
Values marked *paper* are fixed by the paper; all others are our choices (see README).
Regenerate from the dataclass defaults: python -m uav_common.default_config world.yaml PATH""",
    'baselines.yaml': """The heuristic baselines of uav-relay-marl (uav_agent.baselines).
Regenerate from the dataclass defaults: python -m uav_common.default_config baselines.yaml PATH""",
    'train.yaml': """Training of uav-relay-marl (uav_train, trainer_node), its curriculum too.
Pairs with world.yaml. Values marked *paper* are the paper's (Table I); the others are ours.
Regenerate from the dataclass defaults: python -m uav_common.default_config train.yaml PATH""",
    'swarm.yaml': """How a mission runs over the ROS 2 graph (uav_swarm and every node it starts).
Regenerate from the dataclass defaults: python -m uav_common.default_config swarm.yaml PATH""",
}


def main(argv=None):
    """Write the default parameter file ``FILE`` to ``PATH``."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('file', choices=sorted(registry.FILES), help='which shipped file')
    parser.add_argument('path', help='where to write the YAML')
    args = parser.parse_args(argv)
    dump_params(registry.default_sections(args.file), args.path, header=HEADERS[args.file])
    print(f'default_config: wrote {args.path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
