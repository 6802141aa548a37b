#!/usr/bin/env bash
# tests/test_control_plane.py's forgery mission (train, 4 worlds x 1200 ticks, a rogue node
# flooding forged weights, actions and transitions) under swarm.scheduling batch and normal,
# alternated, with every process of the test capped at QUOTA us of CPU per 100 ms
# (default 60000: 0.6 of a core) by a cgroup-v1 cpu controller, to see whether the policy
# matters on a machine with little CPU to give. Needs root and /sys/fs/cgroup/cpu.
#   bash docs/runs/bench/sched/throttled/run.sh [pairs] > docs/runs/bench/sched/throttled/run.log
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../../../.." && pwd)
cd "$root"
source scripts/env.sh
pairs=${1:-2}
quota=${QUOTA:-60000}
cg=/sys/fs/cgroup/cpu/uav_sched_throttled
mkdir -p "$cg"
echo 100000 > "$cg/cpu.cfs_period_us"
echo "$quota" > "$cg/cpu.cfs_quota_us"
variant=tests/test_zz_control_plane_normal.py  # the same test, swarm.scheduling=normal
sed "s/'--set', 'swarm.action_timeout_s=5.0'\]/'--set', 'swarm.action_timeout_s=5.0', '--set', 'swarm.scheduling=normal']/" \
  tests/test_control_plane.py > "$variant"
grep -q 'swarm.scheduling=normal' "$variant"
trap 'rm -f "$variant"' EXIT
echo "cpu quota $quota us per 100 ms; $pairs pairs"
for pair in $(seq "$pairs"); do
  for policy in batch normal; do
    test=tests/test_control_plane.py
    [ "$policy" = normal ] && test=$variant
    base=$(mktemp -d)
    start=$(date +%s)
    # shellcheck disable=SC2016
    bash -c 'echo $$ > '"$cg"'/cgroup.procs; exec "$@"' _ \
      python -m pytest -q -p no:cacheprovider --basetemp "$base" "$test" > "$base.log" 2>&1 \
      || grep -E 'error:|^E  ' "$base.log" | head -3
    tail -1 "$base.log"
    python - "$base" "$policy" "$pair" "$(( $(date +%s) - start ))" <<'PY' || true
import glob, json, sys
base, policy, pair, total = sys.argv[1:]
found = glob.glob(f'{base}/*/run/summary.json')
if not found:
    sys.exit(f'pair {pair} {policy}: test {total} s, no summary (the mission did not finish)')
s = json.load(open(found[0]))
world = s['tick_phases_ms']['world']
print(f"pair {pair} {policy}: test {total} s, mission {s['wall_s']:.1f} s, tick p50 "
      f"{s['tick_ms_p50']:.1f} ms, fallbacks {s['fallbacks']}, world step wall/cpu p50 "
      f"{world['wall_ms_p50']:.2f}/{world['cpu_ms_p50']:.2f} ms", flush=True)
PY
    rm -rf "$base" "$base.log"
  done
done
