"""
Benchmark the bags: recording cost at the swarm's top tick rate, and offline ingestion.

    uav_bench bags --json runs/bench_bags.json [--quick]

1. Recording: the same ``execute`` mission at B = 1 (the highest tick rate) flown twice in
   this run, without and with ``--record``; the recorder's CPU time over the mission's
   ticks (from /proc, between the simulator's "graph connected" and its summary) as a
   fraction of one core, the tick rates side by side, and whether every tick of every
   recorded topic is in the bag. Targets: nothing dropped, at most 10 % of one core.
2. Offline ingestion: a B = 64 mission recorded, then every transition read back and
   decoded into learner batches (``uav_trainer.bag_training.bag_transitions``, what
   ``uav_train --from-bag`` does before learning), in transitions per second. Target:
   at least 50,000 transitions/s.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from uav_bringup.supervisor import node_pids
from uav_common.bags import read_metadata
from uav_common.registry import resolve_sections
from uav_common.world_config import WorldConfig
from uav_tools.harness import REPO, write_json
from uav_trainer.bag_training import bag_transitions

TICK_TOPICS = ('/transition', '/world_state', '/uav_0/observation', '/uav_4/action')


def launcher(mode_args, run_dir, log):
    """Start the launcher in the background; return the Popen."""
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', *mode_args, '--run-dir',
               str(run_dir)]
    return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, cwd=REPO)


def cpu_seconds(pid):
    """Return user + system CPU seconds of a process."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def wait_for(predicate, timeout, what):
    """Poll ``predicate`` every 10 ms until true; raise naming ``what`` after ``timeout``."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f'bench_bags: timed out waiting for {what}')
        time.sleep(0.01)


def fly(root, name, steps, worlds, record):
    """Fly one execute mission; return its summary (and the recorder's CPU share)."""
    run_dir = root / name
    args = ['execute', '--worlds', str(worlds), '--steps', str(steps)]
    with open(root / f'{name}.log', 'w') as log:
        process = launcher(args + (['--record'] if record else []), run_dir, log)
        sim_log = run_dir / 'logs' / 'sim.log'
        wait_for(lambda: sim_log.exists() and 'graph connected' in sim_log.read_text(), 180,
                 f'{name}: graph')
        result = {}
        if record:
            wait_for(lambda: 'recorder' in node_pids(run_dir), 60, f'{name}: recorder')
            recorder = node_pids(run_dir)['recorder']
            start_cpu, start = cpu_seconds(recorder), time.monotonic()
            wait_for(lambda: (run_dir / 'summary.json').exists(), 600, f'{name}: mission')
            result['recorder_core_fraction'] = ((cpu_seconds(recorder) - start_cpu)
                                                / (time.monotonic() - start))
        if process.wait(600) != 0:
            raise RuntimeError(f'bench_bags: {name} failed; see {root / name}.log')
    summary = json.loads((run_dir / 'summary.json').read_text())
    result.update(ticks_per_s=summary['ticks_per_s'], ticks=summary['ticks'])
    if record:
        counts = {e['topic_metadata']['name']: e['message_count']
                  for e in read_metadata(run_dir / 'bag')['topics_with_message_count']}
        result['dropped'] = {t: summary['ticks'] - counts.get(t, 0) for t in TICK_TOPICS}
        result['bag'] = str(run_dir / 'bag')
    return result


def ingest(bag):
    """
    Return transitions/s of reading and decoding a bag's transitions into batches.

    The learner is built for the world the mission flew (its run folder's ``config.yaml``,
    as ``uav_train --from-bag`` reads it; the default policy's world is not the default one).
    """
    recorded = bag.parent / 'config.yaml'
    world = resolve_sections([recorded], [])['world'] if recorded.is_file() else WorldConfig()
    start = time.perf_counter()
    count = sum(len(batch['global_reward']) for batch in bag_transitions([bag], world))
    return count, count / (time.perf_counter() - start)


def main(argv=None):
    """Run both measurements, print them, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--json', type=Path)
    parser.add_argument('--quick', action='store_true', help='shorter missions')
    args = parser.parse_args(argv)
    steps = 400 if args.quick else 2000
    with tempfile.TemporaryDirectory(prefix='bench_bags-') as tmp:
        root = Path(tmp)
        print(f'bench_bags: B=1 x {steps} ticks without a recorder...', flush=True)
        plain = fly(root, 'plain', steps, 1, record=False)
        print('bench_bags: the same with --record...', flush=True)
        recorded = fly(root, 'recorded', steps, 1, record=True)
        print('bench_bags: B=64 mission recorded for ingestion...', flush=True)
        big = fly(root, 'big', 100 if args.quick else 400, 64, record=True)
        count, rate = ingest(Path(big['bag']))
    result = {
        'recording': {'ticks': steps, 'ticks_per_s_without': plain['ticks_per_s'],
                      'ticks_per_s_with': recorded['ticks_per_s'],
                      'recorder_core_fraction': recorded['recorder_core_fraction'],
                      'dropped': recorded['dropped']},
        'ingestion': {'transitions': count, 'transitions_per_s': rate},
    }
    dropped = sum(recorded['dropped'].values())
    result['targets'] = {
        'nothing_dropped': {'value': dropped, 'met': dropped == 0},
        'recorder_at_most_10pct_core': {'value': recorded['recorder_core_fraction'],
                                        'met': recorded['recorder_core_fraction'] <= 0.10},
        'ingestion_50k_per_s': {'value': rate, 'met': rate >= 50_000},
    }
    print(f'recording at B=1: {plain["ticks_per_s"]:.0f} ticks/s without, '
          f'{recorded["ticks_per_s"]:.0f} with the recorder; recorder '
          f'{100 * recorded["recorder_core_fraction"]:.1f} % of one core; dropped {dropped} '
          f'({recorded["dropped"]})')
    print(f'ingestion: {count} transitions at {rate:,.0f} transitions/s')
    for name, target in result['targets'].items():
        print(f'target {name}: {target["value"]:.4g} -> {"met" if target["met"] else "MISSED"}')
    write_json(args.json, result)
    return 0


if __name__ == '__main__':
    sys.exit(main())
