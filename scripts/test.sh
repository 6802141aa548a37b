#!/usr/bin/env bash
# Run the whole test suite: unit, invariant, smoke, multi-process integration and lint.
# Sets the project up first when needed (scripts/setup.sh is a no-op when nothing changed).
#
#   scripts/test.sh                 everything
#   scripts/test.sh -k roundtrip    extra arguments go to pytest
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
scripts/setup.sh
# shellcheck source=/dev/null
source scripts/env.sh
exec python -m pytest "$@"
