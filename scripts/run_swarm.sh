#!/usr/bin/env bash
# The main job: start the swarm (simulator, one agent per UAV, trainer) as ROS 2 processes.
#
#   scripts/run_swarm.sh                       # ctde_default vs safe_greedy, one short mission
#   scripts/run_swarm.sh execute --checkpoint models/ctde_default.pt --worlds 16 --steps 100
#   scripts/run_swarm.sh baseline safe_greedy --worlds 16 --steps 100
#   scripts/run_swarm.sh train --worlds 16 --steps 5000
#   scripts/run_swarm.sh --help                # every option (uav_bringup/uav_swarm.py)
#
# Sets the project up if needed (scripts/setup.sh), then hands over to uav_swarm in this
# same process (exec), so Ctrl-C or SIGTERM to this script reaches the launcher, which
# stops every node it started. The last line printed is `run folder: PATH`. Relative paths
# are taken from where you call it; runs go to <repo>/runs/ unless --run-dir says otherwise.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh" >&2
# shellcheck source=/dev/null
source "$root/scripts/env.sh"
exec python -m uav_bringup.uav_swarm "$@"
