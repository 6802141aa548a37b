#!/usr/bin/env bash
# Run the whole test suite: unit, invariant, smoke, multi-process integration and lint.
# Sets the project up first when needed (scripts/setup.sh is a no-op when nothing changed).
#
#   scripts/test.sh                 everything
#   scripts/test.sh -k roundtrip    extra arguments go to pytest
#   scripts/test.sh --unit          only the quick pure tests (pytest -m unit; under a minute)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
scripts/setup.sh
# shellcheck source=/dev/null
source scripts/env.sh
if [ "${1:-}" = --unit ]; then
  shift
  exec python -m pytest -m unit "$@"
fi
exec python -m pytest "$@"
