#!/usr/bin/env bash
# Fly N short execute missions (B = 16, 600 ticks, the compiled world) one after another and
# say, per mission, how long the launcher took and whether a node's teardown hung; while they
# fly, a watcher attaches gdb to any node still alive 4 s after the simulator has gone (a hung
# teardown: stop_node's watchdog ends it after 10 s) and writes every thread's native stack.
#   docs/runs/faults/teardown_hang/run.sh [N] [OUT]     (defaults: 150, /tmp/teardown_hang)
set -uo pipefail
n=${1:-150}
out=${2:-/tmp/teardown_hang}
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../../.." && pwd)
mkdir -p "$out"
# shellcheck source=/dev/null
source "$root/scripts/env.sh"
export UAV_WORLD_KERNEL=numba
watch() {
  while true; do
    if ! pgrep -x sim > /dev/null; then
      for pid in $(ps -eo pid=,comm= | awk '$2 ~ /^(agent_[0-9]|monitor|trainer|recorder)$/ {print $1}'); do
        [ -e "$out/gdb_$pid.txt" ] && continue
        sleep 4
        if [ -e "/proc/$pid" ] && ! pgrep -x sim > /dev/null; then
          gdb -p "$pid" -batch -ex 'thread apply all bt' > "$out/gdb_$pid.txt" 2>&1
          echo "gdb'd $pid $(cat /proc/"$pid"/comm 2>/dev/null)"
        fi
      done
    fi
    sleep 0.5
  done
}
watch >> "$out/watch.log" 2>&1 &
watcher=$!
trap 'kill $watcher' EXIT
for i in $(seq 1 "$n"); do
  start=$(date +%s.%N)
  python -m uav_bringup.uav_swarm execute --worlds 16 --steps 600 --run-dir "$out/r$i" \
    > "$out/r$i.log" 2>&1
  status=$?
  echo "$i rc=$status $(python -c "print(round($(date +%s.%N) - $start, 1))") s" \
       "$(grep -cE 'did not stop|ended itself' "$out/r$i.log") hung"
done
