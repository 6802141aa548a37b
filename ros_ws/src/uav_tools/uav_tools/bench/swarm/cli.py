"""
Benchmark the swarm through the ROS 2 graph against the same work in-process.

    uav_bench swarm --json runs/bench_swarm.json [--quick]

Measured in one run (run this with ``scripts/env.sh`` sourced):

1. Execution through the real graph: for each B, ``uav_swarm execute --checkpoint CKPT
   --worlds B --steps S`` as a subprocess (its output goes to a log; the launcher reserves a
   fresh ROS domain itself). Ticks/s, env-steps/s (= ticks/s x B) and the p50 / p99 tick
   round trip come from the run's ``summary.json``, whose ``wall_s`` covers the ticks only:
   process start, imports and discovery (reported beside as ``startup_s``, launch to the
   simulator's "graph connected") and the plots drawn after the mission are excluded; the
   first tick (which waits for the agents' first actions) and the warm-up are included.
   ``steady_ticks_per_s`` (from the simulator's metrics in ``metrics.csv``) leaves out its
   first metrics window (0.5 s) and is reported beside, for information only. Beside them,
   where the simulator's ticks went: the median wall and CPU ms of each phase of a tick
   (``summary.json``'s ``tick_phases_ms``, ``uav_relay_sim.tick_phases``).
2. Beside each graph run, the in-process world of the same B and S: ``RelayWorld`` stepped
   with the same greedy actors (``GreedyActorPolicy``, each agent's own slice, as the agent
   nodes fly them: numpy, no torch), env-steps/s. ``--only graph`` runs 1 and 2 alone (set
   ``UAV_WORLD_KERNEL=numba`` for both sides on the compiled world).
3. Weight-push latency: one short ``uav_swarm train`` run; for each weight version >= 2,
   the time from the trainer's publish (``weights.csv``) to the first action flown with it
   (``summary.json``: ``version_first_seen``). That is the first of the N agents to fly it;
   it includes transport, the agent's checks and up to one tick waiting for its next
   observation.
4. Online training through the graph vs in-process at the same budget (S ticks x B worlds)
   and update ratio: ``uav_swarm train`` vs ``uav_train`` with the same settings and an
   evaluation only at the end (one episode). Graph: the simulator's "graph connected" to
   the trainer's "training done" (every tick flown and every owed update run). In-process:
   ``wall_s`` of the last row of its ``metrics.csv`` (the training loop, its log rows and
   the final one-episode greedy evaluation). Both exclude process start, imports, the
   baselines' evaluation (in-process) or discovery (graph), and the final checkpoint and
   policy files; the subprocesses' total wall times are reported as well.

5. The cost of the authenticated control plane (``uav_common.auth``): B = 1 execute
   missions with and without the mission key (``--set swarm.key_file=''``), alternated
   ``--auth-pairs`` times (the order flipping every pair), their median ticks/s side by
   side, the ratio of the medians with a 95 % bootstrap interval (the machine's
   run-to-run spread) and each pair's ratio; the same for the simulator's CPU per tick
   (the median of ``tick_phases_ms``' whole tick in each mission: tried in the hope that
   it was less exposed than the wall time to the scheduling of seven processes on two
   cores, which bench_auth_9 did not bear out; it is also the simulator's share of the
   key's work only, its checks of the actions; the agents' tags are not in it); the
   weight-push latency of 3. with and without the key; and, in this process, the time to
   tag one agent's weights (the checkpoint's architecture) and to check them, and to tag
   and check one Action and one Transition at B = 1. ``--only auth`` runs this part alone.

6. The cost of ``/viz/markers``: B = 1 execute missions with nobody subscribed to it and
   with a subscriber (a separate process taking the serialized markers, as a Foxglove/RViz
   bridge forwards them), alternated ``--viz-pairs`` times (the order flipping every pair)
   on one reserved domain, their median ticks/s side by side; and, in this process, what a
   tick costs the simulator either way: building one MarkerArray, and the subscription-
   count check that is all a tick does when nobody subscribes. ``--only viz`` runs this
   part alone.

7. Start-up and shut-down of the default mission (``scripts/run_swarm.sh``'s job: the
   learned policy, then safe_greedy, 100 ticks of 16 worlds each, with their plots): the
   script's wall time, and per mission launch -> first tick and last tick -> every
   process exited (``summary.json``'s ``phases_s``), with the nodes forked from the
   launcher (``--spawn fork``, the default), started as fresh interpreters (``--spawn
   exec``, the previous way) and forked with the world on its compiled kernel
   (``UAV_WORLD_KERNEL=numba``: what importing numba and loading its cache cost), each
   ``--startup-pairs`` times, the order rotating. ``--only startup`` runs this part alone;
   with ``--baseline REF`` it also runs REF's ``scripts/run_swarm.sh`` (its tree as in 8.)
   in the same rotation and prints the wall ratio this / REF.

8. With ``--baseline REF``: this checkout against commit REF, side by side. REF is checked
   out in a git worktree and built there (sharing ``.venv``, so it must pin the same
   packages); per pair of alternated runs (ABBA, ``--baseline-pairs``) each tree flies
   B = 1 and B = 64 execute missions, a recorded B = 64 mission, the weight-push run of 3.
   and the online training of 4.; medians and the ratios this / REF, with the recording's
   cost as recorded / unrecorded B = 64 tick rate. ``--only baseline`` runs this part alone.
9. The compiled world's threads (``--only threads``): execute missions at B =
   ``--threads-size`` (256) on the compiled world, its blocks shared by the default
   threads (``RelayWorld.threads``) against one thread (``UAV_WORLD_THREADS=1``), alternated
   ``--threads-pairs`` times (ABBA); ticks/s of each and the ratio of their medians.
10. The nodes' scheduling policy (``--only sched``): execute missions on the compiled world
   at each of ``--sched-sizes`` (1, 64, 256) with ``swarm.scheduling=batch`` (the default:
   agents, trainer and recorder under SCHED_BATCH) against ``normal``, alternated
   ``--sched-pairs`` times (ABBA); per B the median of the pair ratios with its interval
   and the simulator's median tick phases; then a recorded B = 64 mission, the online
   training of 4. and the weight push of 3. under each policy, alternated.
11. Training through the graph at a chosen configuration (``--only training``): part 4's
   two trainings with ``--train-config`` files (e.g. the release overlay), at B =
   ``--train-worlds`` and ``--train-env-steps``, alternated ``--training-pairs`` times (the
   order flipping); each pair's graph / in-process wall ratio and their median (target
   <= 1.3).

The targets (B = 1: >= 250 ticks/s and p99 <= 10 ms; B = 64: >= 10,000 env-steps/s; online
training <= 1.5x in-process; authentication <= 5 % of the B = 1 tick rate and <= 2 ms per
weight push; markers: <= 10 % of the B = 1 tick rate with a subscriber; the tighter ones
of a 2-core host: B = 1 >= 400 ticks/s with p99 <= 5 ms, B = 64 >= 20,000 and B = 256 >=
60,000 env-steps/s, graph / in-process at B = 256 >= 0.6, the start-up ones of 7. and, with
``--baseline``, recording cost, weight push and online training within 10 % of REF's) are
checked and written with the numbers.

Each part is a module of ``uav_tools.bench.swarm`` (``graph``, ``online`` for 3. and 4.,
``auth``, ``viz``, ``startup``, ``baseline``, ``threads``, ``scheduling``, ``training``; ``full``
runs them all), on the missions of ``missions``; this module is the command line.
"""


import argparse
from pathlib import Path
import shutil
import sys
import tempfile

from uav_tools.bench.swarm import (auth, baseline, full, graph, scheduling, startup,
                                   threads, training, viz)
from uav_tools.bench.swarm.missions import SIZES, TRAIN_ENV_STEPS
from uav_tools.harness import BenchError

PARTS = {'graph': graph.run, 'auth': auth.run, 'viz': viz.run, 'startup': startup.run,
         'baseline': baseline.run, 'threads': threads.run, 'sched': scheduling.run,
         'training': training.run}
"""What ``--only PART`` runs: ``run(args, root)`` of the part's module."""


def parser():
    """Return the command line's parser."""
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument('--sizes', type=int, nargs='+', default=list(SIZES),
                   help='B values of the execute runs')
    p.add_argument('--checkpoint', type=Path, default=Path('models/ctde_default.pt'))
    p.add_argument('--quick', action='store_true', help='shorter runs (a smoke test)')
    p.add_argument('--train-worlds', type=int, default=64,
                   help='B of the online-training comparison')
    p.add_argument('--run-root', type=Path,
                   help='keep every run folder and log here (default: a temporary '
                        'folder, removed at the end)')
    p.add_argument('--auth-pairs', type=int, default=3,
                   help='B = 1 missions with and without the key, alternated')
    p.add_argument('--viz-pairs', type=int, default=3,
                   help='B = 1 missions with and without a markers subscriber, alternated')
    p.add_argument('--startup-pairs', type=int, default=3,
                   help="default missions with forked and exec'ed nodes, alternated")
    p.add_argument('--baseline', metavar='REF',
                   help='part 8: also measure against this commit (e.g. HEAD~3), built in a '
                        'worktree beside this checkout (with --only startup: its '
                        'run_swarm.sh beside this one)')
    p.add_argument('--baseline-pairs', type=int, default=2,
                   help='runs of each tree in the baseline comparison, alternated')
    p.add_argument('--threads-pairs', type=int, default=3,
                   help='compiled-world missions on its default threads and on one')
    p.add_argument('--threads-size', type=int, default=256,
                   help='B of the --only threads missions')
    p.add_argument('--sched-pairs', type=int, default=3,
                   help='missions with the nodes under SCHED_BATCH and under the default '
                        'policy, alternated, per --sched-sizes B')
    p.add_argument('--sched-sizes', type=int, nargs='+', default=[1, 64, 256],
                   help='B values of the --only sched missions')
    p.add_argument('--train-config', type=Path, action='append', default=[],
                   help='--only training: a parameter file both trainings read '
                        '(repeatable, e.g. ctde_release.yaml)')
    p.add_argument('--train-env-steps', type=int, default=TRAIN_ENV_STEPS,
                   help='--only training: the env-step budget of each training')
    p.add_argument('--training-pairs', type=int, default=2,
                   help='--only training: trainings each way, alternated')
    p.add_argument('--only', choices=tuple(PARTS), help='run one part alone')
    p.add_argument('--json', type=Path)
    return p


def main(argv=None):
    """Measure (every part, or ``--only`` one), print the figures, write the JSON."""
    p = parser()
    args = p.parse_args(argv)
    if not args.checkpoint.is_file():
        p.error(f'--checkpoint {args.checkpoint}: no such file')
    root = args.run_root or Path(tempfile.mkdtemp(prefix='bench_swarm-'))
    root = root.resolve()
    try:
        print(f'uav_bench swarm: runs in {root}', flush=True)
        return (PARTS[args.only] if args.only else full.run)(args, root)
    except BenchError as error:
        print(f'uav_bench swarm: error: {error}', file=sys.stderr)
        return 1
    finally:
        if args.run_root is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == '__main__':
    sys.exit(main())
