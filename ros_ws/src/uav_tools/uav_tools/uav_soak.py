"""
Soak: a long train mission with recording, watched for leaks, stalls and lost data.

    uav_soak --ticks 100000 --worlds 16 --json runs/soak.json

Runs ``uav_swarm train --record`` (the process behind ``run_swarm.sh``) and, once a second,
samples every node process's resident memory (``/proc/<pid>/status``, VmRSS) and the
simulator's tick. At the end it prints, per node, the RSS growth from the warm-up's end
(``--warmup`` of the mission's ticks: the replay fills, learning starts, torch and DDS
allocate what they keep) to the last tick (what the nodes allocate while they write their
summaries and close the bag is shown apart, as the peak after the last tick), and it
checks the mission's own accounting: no fallback actions, every tick learned from by the
trainer (``trainer_summary.json``: received = ticks, none lost) and recorded in the bag
(``/transition``), and the worst tick. The replay is ``--buffer`` transitions (small by
default, so that it is full after the warm-up and its growth is not mistaken for a leak),
and the learner makes ``--updates-per-env-step`` updates (1/320 by default: it keeps up
with B = 16 at a 2-core host's tick rate, so the run ends with the mission; the soak
tests the system, not the learning).
Run it with ``scripts/env.sh`` sourced; the run folder is kept (``--run-dir``).
"""

import argparse
import json
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from uav_bringup.supervisor import node_pids
from uav_tools.harness import write_json


def rss_mib(pid):
    """Return the resident memory of ``pid`` in MiB (None if it is gone)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def last_tick(run_dir):
    """Return the simulator's latest tick from the monitor's metrics.csv (or None)."""
    path = run_dir / 'metrics.csv'
    if not path.exists():
        return None
    with open(path, 'rb') as f:
        f.seek(0, 2)
        f.seek(max(0, f.tell() - 20000))
        lines = f.read().decode(errors='replace').splitlines()[1:]
    ticks = [int(line.split(',')[2]) for line in lines
             if ',sim,' in line and line.count(',') >= 5 and line.split(',')[2].isdigit()]
    return max(ticks) if ticks else None


def bag_transitions(bag):
    """Return the number of /transition messages in a bag folder."""
    from rosbags.highlevel import AnyReader
    from uav_common.bags import typestore
    with AnyReader([bag], default_typestore=typestore()) as reader:
        return sum(c.msgcount for c in reader.connections if c.topic == '/transition')


def growth(samples, since, until=float('inf')):
    """
    Return per node ``{start, end, max, growth, growth_first_half, growth_second_half}``.

    RSS sampled from time ``since`` until (before) ``until``, the mission's last tick: what
    a node allocates after it (the simulator's summary.json and mission.npz, the recorder
    closing its bag) is the shutdown's, not growth, and is reported apart as
    ``after_mission_max_mib``. The two halves split the stretch in time, so a memory that
    levels off (a pool filling to its bound) shows as a second half's growth well below
    the first's, a leak as two similar ones.
    """
    result = {}
    for name, series in samples.items():
        series = [(t, v) for t, v in series if v is not None]
        if len(series) < 4:
            continue
        after = [(t, v) for t, v in series if since <= t < until] or [series[-1]]
        shutdown = [v for t, v in series if t >= until]
        start, end = after[0][1], after[-1][1]
        middle_t = 0.5 * (after[0][0] + after[-1][0])
        middle = next(v for t, v in after if t >= middle_t)
        result[name] = {'start_mib': start, 'end_mib': end,
                        'max_mib': max(v for _, v in after),
                        'growth': (end - start) / start if start else None,
                        'growth_first_half': (middle - start) / start if start else None,
                        'growth_second_half': (end - middle) / start if start else None,
                        'after_mission_max_mib': max(shutdown) if shutdown else None}
    return result


def thinned(samples, every_s=10.0):
    """Return each node's RSS series with one sample per ``every_s`` seconds (for the JSON)."""
    result = {}
    for name, series in samples.items():
        kept, next_t = [], -1.0
        for t, v in series:
            if v is not None and t >= next_t:
                kept.append([round(t, 1), round(v, 2)])
                next_t = t + every_s
        result[name] = kept
    return result


def plot(series, since, until, path):
    """Draw every node's RSS over the soak (PNG); the measured stretch between dashed lines."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figure, axis = plt.subplots(figsize=(8, 4.5))
    for name, points in sorted(series.items()):
        if points:
            t, v = zip(*points)
            axis.plot(t, v, label=name)
    axis.axvline(since, color='grey', linestyle='--', label='warm-up ends')
    axis.axvline(until, color='black', linestyle=':', label='last tick')
    axis.set(xlabel='wall time (s)', ylabel='RSS (MiB)', yscale='log',
             title='soak: resident memory of every node')
    axis.legend(fontsize=7, ncol=3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def parser():
    """Return the command line's parser."""
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument('--ticks', type=int, default=3000)
    p.add_argument('--worlds', type=int, default=16)
    p.add_argument('--buffer', type=int, default=20000,
                   help='replay capacity in transitions (full after the warm-up)')
    p.add_argument('--warmup', type=float, default=0.25,
                   help="fraction of the mission's ticks before RSS growth is measured")
    p.add_argument('--updates-per-env-step', type=float, default=1 / 320,
                   help='learner updates per env step: low, so that the learner keeps up '
                        'with the ticks and the run ends with the mission')
    p.add_argument('--max-growth', type=float, default=0.10)
    p.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE',
                   help='passed on to uav_swarm (e.g. swarm.transition_depth=100)')
    p.add_argument('--run-dir', type=Path)
    p.add_argument('--json', type=Path)
    p.add_argument('--plot', type=Path, help="draw every node's RSS over time (PNG)")
    return p


def watch(args, command, run_dir, log):
    """Run the launcher, sampling every node's RSS and the tick once a second."""
    samples, ticks = {}, []
    begin = time.monotonic()
    with open(log, 'wb') as out:
        launcher = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT)
        next_print = 0.0
        while launcher.poll() is None:
            now = time.monotonic() - begin
            for name, pid in node_pids(run_dir).items():
                samples.setdefault(name, []).append((now, rss_mib(pid)))
            tick = last_tick(run_dir)
            if tick is not None:
                ticks.append((now, tick))
            if now >= next_print:
                total = sum(s[-1][1] or 0 for s in samples.values() if s)
                print(f'soak: {now:7.0f} s, tick {tick}/{args.ticks}, RSS of all nodes '
                      f'{total:,.0f} MiB', flush=True)
                next_print = now + 60
            time.sleep(1.0)
    return launcher.returncode, time.monotonic() - begin, samples, ticks


def mission_checks(args, run_dir, report):
    """Add the mission's own accounting to ``report``; return its checks."""
    summary = json.loads((run_dir / 'summary.json').read_text())
    trainer = json.loads((run_dir / 'trainer_summary.json').read_text())
    recorded = bag_transitions(run_dir / 'bag')
    report.update(fallbacks=summary['fallbacks'], tick_ms_p50=summary['tick_ms_p50'],
                  tick_ms_p99=summary['tick_ms_p99'], tick_ms_max=summary['tick_ms_max'],
                  ticks_per_s=summary['ticks_per_s'], trainer=trainer,
                  recorded_transitions=recorded)
    return {
        'no fallbacks': summary['fallbacks'] == 0,
        'every tick learned from': (trainer['received_ticks'] == args.ticks
                                    and trainer['lost_ticks'] == 0),
        'every tick recorded': recorded == args.ticks,
    }


def print_report(args, report, wall):
    """Print each node's RSS growth, the mission's figures and every check."""
    for name, r in sorted(report['rss'].items()):
        shutdown = r['after_mission_max_mib']
        print(f'soak: {name:10s} RSS {r["start_mib"]:8.1f} -> {r["end_mib"]:8.1f} MiB after the '
              f'warm-up ({r["growth"]:+.1%}: {r["growth_first_half"]:+.1%} then '
              f'{r["growth_second_half"]:+.1%}; max {r["max_mib"]:.1f}; after the last tick '
              f'{"-" if shutdown is None else f"{shutdown:.1f}"})')
    if 'tick_ms_max' in report:
        print(f'soak: {args.ticks} ticks of {args.worlds} worlds in {wall:.0f} s, '
              f'{report["ticks_per_s"]:.1f} ticks/s; tick p50 {report["tick_ms_p50"]:.1f} ms, '
              f'p99 {report["tick_ms_p99"]:.1f} ms, worst {report["tick_ms_max"]:.1f} ms; '
              f'{report["fallbacks"]} fallbacks; {report["recorded_transitions"]} transitions '
              f'recorded; trainer received {report["trainer"]["received_ticks"]}, lost '
              f'{report["trainer"]["lost_ticks"]}')
    for check, passed in report['checks'].items():
        print(f'soak: {check}: {"ok" if passed else "FAILED"}')


def main(argv=None):
    """Soak, print the report, write the JSON; exit 1 if a check fails."""
    args = parser().parse_args(argv)
    run_dir = (args.run_dir or Path(tempfile.mkdtemp(prefix='soak-')) / 'run').resolve()
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', 'train', '--record',
               '--worlds', str(args.worlds), '--steps', str(args.ticks),
               '--run-dir', str(run_dir), '--set', f'training.buffer_size={args.buffer}',
               '--set', 'training.learning_starts=2000',
               '--set', f'training.update_to_data_ratio={args.updates_per_env_step}',
               *[arg for value in args.set for arg in ('--set', value)]]
    log = run_dir.parent / f'{run_dir.name}.launcher.log'
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    print(f'soak: {" ".join(command[2:])}; launcher output in {log}', flush=True)
    status, wall, samples, ticks = watch(args, command, run_dir, log)
    report = {'ticks': args.ticks, 'worlds': args.worlds, 'buffer': args.buffer,
              'wall_s': wall, 'launcher_status': status, 'run_dir': str(run_dir)}
    # The warm-up ends at the sample where the simulator passed that fraction of its ticks
    # (process start, imports and discovery come before tick 0).
    since = next((t for t, tick in ticks if tick >= args.warmup * args.ticks), wall)
    # The mission ends at the first sample that saw the last tick: later ones are shutdown.
    until = next((t for t, tick in ticks if tick >= args.ticks), wall)
    report.update(rss=growth(samples, since, until), warmup_ends_s=since,
                  mission_ends_s=until, rss_series_mib=thinned(samples), settings=args.set)
    if args.plot:
        plot(report['rss_series_mib'], since, until, args.plot)
    checks = {'launcher exited 0': status == 0}
    if status == 0:
        checks.update(mission_checks(args, run_dir, report))
    checks[f'RSS growth <= {args.max_growth:.0%} after the warm-up'] = all(
        r['growth'] is not None and r['growth'] <= args.max_growth
        for r in report['rss'].values())
    report['checks'] = checks
    print_report(args, report, wall)
    write_json(args.json, report)
    return 0 if all(checks.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
