#!/usr/bin/env bash
# The main job: start the swarm (simulator, one agent per UAV, trainer) as ROS 2 processes.
#
#   scripts/run_swarm.sh [train|execute|baseline NAME] [options]
#
# Not there yet: the world model, the learner and the nodes land with issues 3 to 5 (see
# README.md). Until then this sets the project up and says so, with a non-zero exit.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh"
echo 'run_swarm: the simulator, agent and trainer nodes are not implemented yet' >&2
echo 'run_swarm: (they land with issues 3-5); the workspace is built: scripts/test.sh runs' >&2
exit 2
