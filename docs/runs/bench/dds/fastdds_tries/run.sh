#!/usr/bin/env bash
# Fast DDS settings tried against the default profile (B = 256 through the graph), none kept.
# Each profile replaces ros_ws/src/uav_bringup/config/fastdds.xml for one run, alternated
# with it. Run from the repository root after `source scripts/env.sh`; writes the logs
# beside this script. perf (for the context-switch counts) is optional.
set -u
parts=${1:-123}  # e.g. 23: only the bench_dds parts
here=docs/runs/bench/dds/fastdds_tries
default=ros_ws/src/uav_bringup/config/fastdds.xml
export UAV_WORLD_KERNEL=numba

if [[ $parts == *1* ]]; then
# 1. Writers without heartbeat piggyback: B = 256 missions, ABBA, 4 pairs.
for p in $here/piggyback_off.xml $default $default $here/piggyback_off.xml \
         $here/piggyback_off.xml $default $default $here/piggyback_off.xml; do
    echo "== $(basename "$p")"
    FASTRTPS_DEFAULT_PROFILES_FILE=$p python scripts/bench_swarm.py --only graph --sizes 256 \
        2>&1 | grep -E '^graph|where'
done > $here/bench_swarm_256_piggyback.log
fi

if [[ $parts == *2* ]]; then
# 2. The same, one exchange at B = 1 (bench_dds), with the machine's context switches.
for p in $default $here/piggyback_off.xml $default $here/piggyback_off.xml; do
    echo "== $(basename "$p")"
    if command -v perf > /dev/null; then
        FASTRTPS_DEFAULT_PROFILES_FILE=$p perf stat -e context-switches -a -x, -o /dev/stdout \
            python scripts/bench_dds.py --sizes 1 --rounds 3000 --repeats 1 2>&1 \
            | grep -E '^ +1 |context-switches'
    else
        FASTRTPS_DEFAULT_PROFILES_FILE=$p python scripts/bench_dds.py --sizes 1 --rounds 3000 \
            --repeats 1 2>&1 | tail -1
    fi
done > $here/bench_dds_piggyback.log
fi

if [[ $parts == *3* ]]; then
# 3. Shared memory only, with its default message size and with 1 MB (a B = 256
#    Observation, 78 kB, then travels unfragmented), one exchange at B = 256.
for p in $default $here/shm_only_1mb.xml $here/shm_only.xml \
         $default $here/shm_only_1mb.xml $here/shm_only.xml; do
    echo "== $(basename "$p")"
    FASTRTPS_DEFAULT_PROFILES_FILE=$p python scripts/bench_dds.py --sizes 256 --rounds 1500 \
        --repeats 1 2>&1 | tail -1
done > $here/bench_dds_shm.log
fi
