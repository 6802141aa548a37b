"""
Benchmark an agent's forward pass (``Actor.greedy``) against a previous revision's.

    uav_bench actor --previous 1119d84 --json runs/bench_actor.json

Loads one agent's actor of ``--checkpoint`` (the default policy) with this checkout's
``uav_agent/actor.py`` and with ``actor.py`` as it was at git revision ``--previous``
(loaded as a module of its own), and times ``greedy`` on the same observations and masks
at each B, interleaved, the median of ``--repeats`` rounds of calls; it prints microseconds
per call and the ratio previous / today, and checks that both choose the same actions from
the same Q-values, bit for bit. By default numpy's OpenBLAS runs one thread, as in an agent
node (``--blas-threads``: it must be set before numpy loads, so it is read here first).
"""

import argparse
import os
from pathlib import Path
import statistics
import sys
import tempfile
import time

from uav_tools import previous_revision
from uav_tools.harness import REPO, write_json

ACTOR_PATH = 'ros_ws/src/uav_agent/uav_agent/actor.py'


def load_previous(revision, folder):
    """Import ``actor.py`` as it was at git ``revision`` (a module of its own)."""
    return previous_revision.load_previous('uav_bench actor', ACTOR_PATH, revision, folder)


def per_call_us(function, calls):
    """Return the mean wall time of ``function()`` over ``calls`` calls, in microseconds."""
    start = time.perf_counter()
    for _ in range(calls):
        function()
    return (time.perf_counter() - start) / calls * 1e6


def parser():
    """Return the command line's parser."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--previous', required=True, metavar='REV')
    p.add_argument('--checkpoint', type=Path, default=REPO / 'models' / 'ctde_default.pt')
    p.add_argument('--agent', type=int, default=0)
    p.add_argument('--sizes', type=int, nargs='+', default=[1, 16, 64, 256, 1024])
    p.add_argument('--repeats', type=int, default=9, help='rounds; the median is kept')
    p.add_argument('--env-steps', type=int, default=50_000,
                   help='rows per round of one implementation (calls x B)')
    p.add_argument('--blas-threads', default='1')
    p.add_argument('--json', type=Path)
    return p


def main(argv=None):
    """Time today's actor and the previous one side by side; print and write the figures."""
    args = parser().parse_args(argv)
    os.environ['OPENBLAS_NUM_THREADS'] = args.blas_threads
    import numpy as np
    from uav_agent.actor import Actor
    from uav_agent.policy_format import agent_tensors, read_policy
    meta, state, _ = read_policy(args.checkpoint)
    tensors = agent_tensors(state, meta['hidden'], args.agent, meta['num_actions'])
    with tempfile.TemporaryDirectory() as folder:
        previous_module = load_previous(args.previous, folder)
    today, previous = (module_actor(meta['obs_dim'], meta['num_actions'], meta['hidden'])
                       for module_actor in (Actor, previous_module.Actor))
    today.load_tensors(tensors)
    previous.load_tensors(tensors)  # each keeps the weights in its own layout
    rng = np.random.default_rng(0)
    checkpoint = args.checkpoint.resolve()
    shown = checkpoint.relative_to(REPO) if checkpoint.is_relative_to(REPO) else checkpoint
    result = {'previous': args.previous, 'checkpoint': str(shown),
              'agent': args.agent, 'architecture': today.architecture,
              'blas_threads': args.blas_threads, 'us_per_call': {}, 'previous_us_per_call': {},
              'ratio': {}}
    print(f'uav_bench actor: {today.architecture}, {today.obs_dim} inputs, OPENBLAS_NUM_THREADS='
          f'{args.blas_threads}; median of {args.repeats} rounds')
    print(f'{"B":>6} {"today us/call":>14} {args.previous + " us/call":>20} '
          f'{"previous/today":>15}')
    for size in args.sizes:
        observations = (rng.normal(size=(size, today.obs_dim)) * 3).astype(np.float32)
        mask = rng.random((size, today.num_actions)) < 0.7
        mask[:, 0] = True
        if not (np.array_equal(today.q_values(observations), previous.q_values(observations))
                and np.array_equal(today.greedy(observations, mask),
                                   previous.greedy(observations, mask))):
            print(f'uav_bench actor: today and {args.previous} differ at B={size}',
                  file=sys.stderr)
            return 1
        calls = max(20, args.env_steps // size)
        times = {'today': [], 'previous': []}
        for _ in range(args.repeats):  # interleaved: both see the same machine
            for name, actor in (('today', today), ('previous', previous)):
                times[name].append(per_call_us(lambda: actor.greedy(observations, mask),
                                               calls))
        key = str(size)
        result['us_per_call'][key] = statistics.median(times['today'])
        result['previous_us_per_call'][key] = statistics.median(times['previous'])
        result['ratio'][key] = result['previous_us_per_call'][key] / result['us_per_call'][key]
        print(f'{size:>6} {result["us_per_call"][key]:>14.1f} '
              f'{result["previous_us_per_call"][key]:>20.1f} {result["ratio"][key]:>14.2f}x',
              flush=True)
    write_json(args.json, result)
    return 0


if __name__ == '__main__':
    sys.exit(main())
