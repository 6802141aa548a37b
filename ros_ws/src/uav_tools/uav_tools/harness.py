"""
What the benchmarks share: the repository, JSON output, logged runs, A/B order, intervals.

- ``REPO``: the checkout the tools work on (``UAV_RELAY_MARL_ROOT``, set by
  ``scripts/env.sh``, else the one this file is in);
- ``write_json``: a benchmark's result, as every benchmark writes it;
- ``run_logged``: a subprocess with its output in a log, its failure naming the log's tail;
- ``ab_order`` and ``rotated``: the order of alternated runs (ABBA, or a rotation), so that
  no side always runs first;
- ``median_ratio_ci``, ``paired_ratio_ci`` and ``pair_statistics``: the intervals on a
  with/without ratio;
- ``per_call_ms``, ``target``, ``verdict`` and ``machine``: a call's cost, a target and
  whether it was met, and what a benchmark ran on.
"""

import json
import math
import os
from pathlib import Path
import platform
import statistics
import subprocess
import time

import numpy as np


def repo_root():
    """
    Return the repository the tools work on.

    ``UAV_RELAY_MARL_ROOT`` where set (``scripts/env.sh`` sets it), else the checkout that
    holds this file (a symlinked build resolves into ``ros_ws/src``), else the current folder.
    """
    if os.environ.get('UAV_RELAY_MARL_ROOT'):
        return Path(os.environ['UAV_RELAY_MARL_ROOT']).resolve()
    for folder in Path(__file__).resolve().parents:
        if (folder / 'ros_ws' / 'src').is_dir() and (folder / 'scripts' / 'env.sh').is_file():
            return folder
    return Path.cwd().resolve()


REPO = repo_root()
RUN_TIMEOUT_S = 300


def write_json(path, payload):
    """Write ``payload`` to ``path`` (its folders made), indented; nothing if path is None."""
    if path is None:
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2) + '\n')


class BenchError(RuntimeError):
    """A run failed; the message names it and shows its log's tail."""


def run_logged(command, log_path, timeout=RUN_TIMEOUT_S, cwd=None, env=None):
    """
    Run ``command`` with its output in ``log_path``; return (start, seconds).

    :param cwd: where to run it; ``env``: variables added to this process's environment.

    :raises BenchError: if it fails or runs past ``timeout``, with the log's last lines.
    """
    log_path.parent.mkdir(parents=True, exist_ok=True)
    started = time.time()
    begin = time.perf_counter()
    with open(log_path, 'wb') as log:
        try:
            code = subprocess.run(command, stdin=subprocess.DEVNULL, stdout=log,
                                  stderr=subprocess.STDOUT, timeout=timeout, cwd=cwd,
                                  env={**os.environ, **(env or {})}).returncode
        except subprocess.TimeoutExpired:
            code = 'timeout'
    seconds = time.perf_counter() - begin
    if code != 0:
        tail = '\n'.join(log_path.read_text(errors='replace').splitlines()[-20:])
        raise BenchError(f'{" ".join(command)} failed ({code}); last lines of {log_path}:\n'
                         f'{tail}')
    return started, seconds


def ab_order(pair, sides):
    """Return ``sides`` in the order of run ``pair`` (ABBA: reversed every other pair)."""
    sides = list(sides)
    return sides if pair % 2 == 0 else sides[::-1]


def rotated(pair, sides):
    """Return ``sides`` rotated by ``pair``: each runs first in turn."""
    sides = list(sides)
    shift = pair % len(sides)
    return sides[shift:] + sides[:shift]


def median_ratio_ci(a, b, resamples=10000, seed=0):
    """
    Return a 95 % bootstrap interval of median(a) / median(b) (runs resampled per side).

    How far the machine's run-to-run spread leaves the ratio of medians; None for fewer
    than 2 runs a side.
    """
    if min(len(a), len(b)) < 2:
        return None
    rng = np.random.default_rng(seed)
    a, b = np.asarray(a, float), np.asarray(b, float)
    ratios = (np.median(rng.choice(a, (resamples, len(a))), axis=1)
              / np.median(rng.choice(b, (resamples, len(b))), axis=1))
    return [float(x) for x in np.percentile(ratios, [2.5, 97.5])]


def paired_ratio_ci(a, b, resamples=10000, seed=0):
    """
    Return the median of the pair ratios a[i] / b[i] and a 95 % bootstrap interval of it.

    The pairs are resampled whole: each pair's two missions ran back to back, so a drift of
    the machine's speed between pairs (which the per-side interval of ``median_ratio_ci``
    takes as spread) largely cancels in its ratio. The interval is None for fewer than 3
    pairs.
    """
    ratios = np.asarray(a, float) / np.asarray(b, float)
    median = float(np.median(ratios))
    if len(ratios) < 3:
        return median, None
    rng = np.random.default_rng(seed)
    samples = np.median(rng.choice(ratios, (resamples, len(ratios))), axis=1)
    return median, [float(x) for x in np.percentile(samples, [2.5, 97.5])]


T_975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086)
"""Student's t, 97.5 % quantile, for 1..20 degrees of freedom (1.96 beyond)."""


def pair_statistics(this, base):
    """
    Return the ratio this / base over paired runs: geometric mean and its 95 % interval.

    Each pair gives log(this_k / base_k); the interval is the mean log ratio +- t * s /
    sqrt(n) (Student's t, n - 1 degrees of freedom), taken back through exp. One pair has
    no interval (None).
    """
    if len(this) != len(base) or not this:
        raise ValueError(f'need as many runs of each side, got {len(this)} and {len(base)}')
    logs = [math.log(a / b) for a, b in zip(this, base)]
    n = len(logs)
    mean = sum(logs) / n
    if n == 1:
        return {'ratio': math.exp(mean), 'low': None, 'high': None, 'pairs': 1,
                'per_pair': [math.exp(x) for x in logs]}
    sd = math.sqrt(sum((x - mean) ** 2 for x in logs) / (n - 1))
    half = (T_975[n - 2] if n - 1 <= len(T_975) else 1.96) * sd / math.sqrt(n)
    return {'ratio': math.exp(mean), 'low': math.exp(mean - half),
            'high': math.exp(mean + half), 'pairs': n, 'per_pair': [math.exp(x) for x in logs]}


def per_call_ms(function, repeats, before=None):
    """Return the median wall time of ``function()`` over ``repeats`` calls, in ms."""
    times = []
    for _ in range(repeats):
        if before is not None:
            before()  # not timed
        begin = time.perf_counter()
        function()
        times.append((time.perf_counter() - begin) * 1e3)
    return statistics.median(times)


def target(text, value, good):
    """One target: its text, the value measured and whether it was met (None: not measured)."""
    return {'target': text, 'value': value, 'met': None if value is None else bool(good(value))}


def verdict(met):
    """Return how a target's ``met`` is printed."""
    return {True: 'met', False: 'MISSED', None: 'not measured'}[met]


def cpu_model():
    """Return the CPU's model name (``/proc/cpuinfo``), else the platform's processor."""
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def machine():
    """Return what a benchmark ran on and when: the date, the CPU and the load average."""
    return {'date': time.strftime('%Y-%m-%d'), 'cpu': cpu_model(),
            'load_average': os.getloadavg()}
