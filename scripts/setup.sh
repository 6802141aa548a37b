#!/usr/bin/env bash
# One-command setup: .venv with the pinned ROS 2 Jazzy wheels and the rest of the project's
# dependencies, then the colcon build of ros_ws. Safe to run again: with nothing changed it
# only checks two fingerprints and exits in seconds.
#
#   scripts/setup.sh            install what changed, build what changed
#   scripts/setup.sh --rebuild  wipe ros_ws/build and ros_ws/install first
#
# Needs: CPython 3.11 with venv, cmake >= 3.8, a C and a C++ compiler.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv="$root/.venv"
ws="$root/ros_ws"
req="$root/requirements/requirements.txt"
cons="$root/requirements/constraints.txt"

say() { printf 'setup: %s\n' "$*"; }
die() { printf 'setup: error: %s\n' "$*" >&2; exit 1; }

rebuild=0
for arg in "$@"; do
  case "$arg" in
    --rebuild) rebuild=1 ;;
    -h|--help) sed -n '2,9p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument '$arg' (try --help)" ;;
  esac
done

# --- prerequisites -----------------------------------------------------------------------
missing=()
python=''
for candidate in python3.11 python3; do
  if command -v "$candidate" >/dev/null 2>&1 \
      && "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
    python=$(command -v "$candidate")
    break
  fi
done
[ -n "$python" ] || missing+=('CPython 3.11 (Debian/Ubuntu: apt-get install python3.11 python3.11-venv python3.11-dev)')
if [ -n "$python" ] && ! "$python" -c 'import ensurepip, venv' >/dev/null 2>&1; then
  missing+=('the venv module of Python 3.11 (apt-get install python3.11-venv)')
fi
command -v cmake >/dev/null 2>&1 || missing+=('cmake (apt-get install cmake)')
command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 \
  || missing+=('a C compiler (apt-get install gcc)')
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 \
  || missing+=('a C++ compiler (apt-get install g++)')
if [ ${#missing[@]} -gt 0 ]; then
  printf 'setup: error: missing prerequisites:\n' >&2
  printf '  - %s\n' "${missing[@]}" >&2
  exit 1
fi

fingerprint() { cat "$@" | sha256sum | cut -d' ' -f1; }

# --- the virtual environment ---------------------------------------------------------------
if [ ! -x "$venv/bin/python" ]; then
  say "creating $venv with $python"
  "$python" -m venv "$venv"
fi
"$venv/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' \
  || die "$venv is not a Python 3.11 venv: remove it and run again"

want=$(fingerprint "$req" "$cons")
have=$(cat "$venv/.uav_requirements.sha256" 2>/dev/null || true)
if [ "$want" != "$have" ]; then
  say "installing pinned packages into $venv (first run: about a minute)"
  # Some machines' pip config names local indexes that do not exist: drop those warnings.
  set +e
  "$venv/bin/python" -m pip install --disable-pip-version-check --no-input -q \
    -r "$req" -c "$cons" 2>&1 | grep -v 'is neither a file nor a directory'
  status=${PIPESTATUS[0]}
  set -e
  [ "$status" = 0 ] || die 'pip install failed (see above)'
  echo "$want" > "$venv/.uav_requirements.sha256"
  rm -f "$ws/install/.uav_build.sha256"
fi
# Idempotent: rewrites nothing once done, so it is cheap to run every time.
"$venv/bin/python" "$root/scripts/fix_cmake_prefixes.py" "$venv" >/dev/null

# --- the colcon workspace ----------------------------------------------------------------------
if [ "$rebuild" = 1 ]; then
  say 'removing ros_ws/build and ros_ws/install'
  rm -rf "$ws/build" "$ws/install"
fi
sources=$(cd "$ws" && find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc' \
  | LC_ALL=C sort)
want=$( (cd "$ws" && printf '%s\n' "$sources" | xargs -d '\n' sha256sum; \
  cat "$venv/.uav_requirements.sha256") | sha256sum | cut -d' ' -f1)
have=$(cat "$ws/install/.uav_build.sha256" 2>/dev/null || true)
if [ "$want" != "$have" ]; then
  say 'building ros_ws with colcon'
  mkdir -p "$ws/log"
  # The build regenerates each ament_python package's executables (install/<pkg>/lib/<pkg>):
  # drop the old ones first, so a tool that moved to another package leaves no stale copy
  # on PATH (scripts/env.sh puts every lib/<pkg> there).
  for _setup in "$ws"/src/*/setup.py; do
    _pkg=$(basename "$(dirname "$_setup")")
    rm -rf "${ws:?}/install/$_pkg/lib/$_pkg"
  done
  (
    cd "$ws"
    export CMAKE_PREFIX_PATH="$venv" AMENT_PREFIX_PATH="$venv" MAKEFLAGS="-j$(nproc)"
    "$venv/bin/colcon" --log-base log build --symlink-install \
      --event-handlers console_cohesion- console_direct- status- summary+ \
      --cmake-args -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF \
      > "$ws/log/colcon_build.txt" 2>&1 || {
        tail -n 60 "$ws/log/colcon_build.txt" >&2
        echo "setup: error: colcon build failed; full log: $ws/log/colcon_build.txt" >&2
        exit 1
      }
  )
  # The world's compiled step (numba, UAV_WORLD_KERNEL=numba) is compiled once per build
  # into numba's cache beside its source, so no mission or test process pays the compile
  # (~20 s of CPU).
  say 'compiling the world kernel (numba, cached)'
  (
    # shellcheck disable=SC1091
    source "$root/scripts/env.sh" >/dev/null
    python -m uav_relay_sim.world_backend
  ) || { echo 'setup: error: compiling the world kernel (uav_relay_sim/world_kernel*.py) failed' >&2; exit 1; }
  echo "$want" > "$ws/install/.uav_build.sha256"
fi
say "ready: source scripts/env.sh"
