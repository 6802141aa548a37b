"""
Tabulate every recorded run of ``uav_bench swarm --only auth`` (the key's cost at B = 1).

    uav_results auth [docs/runs/bench/auth/*.json ...]

One Markdown row per run, in the runs' order: pairs, the B = 1 tick rates without the key,
the ratio of the medians with its per-side bootstrap interval, the median of the pair ratios
with its interval over the pairs (both recomputed here from the runs' ticks/s, with the
benchmark's own functions in ``uav_tools.harness``, for runs made before it printed them)
and the in-process work of one weight push. docs/security.md's cost table is drawn from it.

    uav_results auth --pool RUN_A RUN_B

adds one row of those runs' pairs taken together (runs of the same code: a pair's ratio is
its own, so pairs of different runs, days or machines pool; the ratio of the medians does
not, and is left out of that row).
"""

import argparse
import json
from pathlib import Path
import re
import statistics
import sys

from uav_tools import harness
from uav_tools.harness import REPO

RUNS = REPO / 'docs' / 'runs' / 'bench' / 'auth'


def run_order(path):
    """Sort key: ``bench_auth.json`` first, then by its number (``_2`` < ``_10``)."""
    match = re.fullmatch(r'bench_auth(?:_(\d+))?', path.stem)
    return (0, int(match.group(1) or 1)) if match else (1, path.stem)


def interval(values):
    """Format a 95 % interval, or a dash when there is none."""
    return f'{values[0]:.3f}-{values[1]:.3f}' if values else '-'


def read_run(path):
    """Return ``(ticks/s with the key, without, its auth part)`` of one run's JSON."""
    auth = json.loads(path.read_text())
    auth = auth.get('auth', auth)  # a whole uav_bench swarm run keeps the part under 'auth'
    with_key = auth['b1_ticks_per_s_with_key']
    without = auth['b1_ticks_per_s_without_key']
    if not (isinstance(with_key, list) and len(with_key) == len(without) > 0):
        raise ValueError(f'{path}: no paired B = 1 runs (b1_ticks_per_s_with_key/without_key)')
    return with_key, without, auth


def row(bench, path):
    """Return the table row of one run's JSON (``--json`` of ``--only auth``)."""
    with_key, without, auth = read_run(path)
    ratio = statistics.median(with_key) / statistics.median(without)
    pair_median, pair_ci = bench.paired_ratio_ci(with_key, without)
    return (f'| `{path.stem}` | {len(with_key)} | {min(without):.0f}-{max(without):.0f} | '
            f'{ratio:.3f} | {interval(bench.median_ratio_ci(with_key, without))} | '
            f'{pair_median:.3f} | {interval(pair_ci)} | {auth["tagging"]["push_ms"]:.2f} |')


def pooled_row(bench, paths, runs):
    """Return the row of the pairs of ``runs`` (``read_run`` of ``paths``) taken together."""
    with_key = [value for run in runs for value in run[0]]
    without = [value for run in runs for value in run[1]]
    pair_median, pair_ci = bench.paired_ratio_ci(with_key, without)
    names = ' + '.join(f'`{path.stem}`' for path in paths)
    return (f'| {names} | {len(with_key)} | {min(without):.0f}-{max(without):.0f} | - | - | '
            f'{pair_median:.3f} | {interval(pair_ci)} | - |')


def main(argv=None):
    """Print the table of the runs given (default: every ``docs/runs/bench/auth/*.json``)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('runs', nargs='*', type=Path)
    parser.add_argument('--pool', nargs='+', metavar='RUN', default=[],
                        help="also one row of these runs' pairs together (names in "
                             f'{RUNS} without .json, or paths)')
    args = parser.parse_args(argv)
    pool = [Path(name) if Path(name).suffix == '.json' else RUNS / f'{name}.json'
            for name in args.pool]
    paths = args.runs or sorted((p for p in RUNS.glob('*.json')
                                 if 'tagging' not in p.stem), key=run_order)
    if not paths:
        parser.error(f'no runs given and none in {RUNS}')
    bench = harness  # the intervals the benchmark prints
    print('| run | pairs | ticks/s without the key | ratio of the medians | per-side 95 % '
          'interval | median pair ratio | 95 % interval over the pairs | push work (ms) |')
    print('|---|---|---|---|---|---|---|---|')
    for path in paths:
        try:
            print(row(bench, path))
        except (OSError, ValueError, KeyError) as error:
            print(f'auth_table: error: {path}: {error!r}', file=sys.stderr)
            return 1
    pooled = []
    for path in pool:
        try:
            pooled.append(read_run(path))
        except (OSError, ValueError, KeyError) as error:
            print(f'auth_table: error: --pool {path}: {error!r}', file=sys.stderr)
            return 1
    if pool:
        print(pooled_row(bench, pool, pooled))
    return 0


if __name__ == '__main__':
    sys.exit(main())
