#!/usr/bin/env bash
# Re-resolve requirements/requirements.txt in a throw-away venv and write the full pinned
# closure to requirements/constraints.txt. Run after changing a pin; commit both files.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3.11 -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install --disable-pip-version-check -q \
  --report "$tmp/report.json" -r "$root/requirements/requirements.txt"
"$tmp/venv/bin/python" - "$tmp/report.json" "$root/requirements/constraints.txt" <<'PY'
import json
import sys

report, out = sys.argv[1:]
pins = sorted(
    (item['metadata']['name'], item['metadata']['version'].split('+')[0])
    for item in json.load(open(report))['install'])
header = [
    '# Every package scripts/setup.sh installs, pinned: the full closure of requirements.txt.',
    '# Regenerate after changing requirements.txt: scripts/lock_requirements.sh',
    '# (torch 2.13.0 is the CPU build on the project machines, from PyPI elsewhere.)',
]
with open(out, 'w') as f:
    f.write('\n'.join(header + [f'{name}=={version}' for name, version in pins]) + '\n')
print(f'lock_requirements: {len(pins)} pins written to {out}')
PY
