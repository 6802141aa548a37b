"""
uav_swarm: start the swarm's nodes as separate ROS 2 processes, watch them, stop them.

    uav_swarm                                 # default: ctde_default vs safe_greedy
    uav_swarm execute --checkpoint models/ctde_default.pt --worlds 16 --steps 100
    uav_swarm baseline safe_greedy --worlds 16 --steps 100
    uav_swarm train --worlds 16 --steps 5000 --set training.learning_starts=2000
    uav_swarm execute --nodes agents --domain-id 42     # only the agents (multi-host)

``scripts/run_swarm.sh`` runs this after setting the project up. Every node is its own
process started with ``--ros-args`` (namespace, the run's resolved params file, its own
``-p`` values); their logs go to ``RUN/logs/<node>.log``, their pids to
``RUN/logs/pids.json``. By default a node process is a fork of this launcher with the
node's modules already imported (``--spawn fork``, ``uav_bringup.node_spawn``: a second or
more less start-up on two cores), else a fresh ``python -m`` interpreter (``--spawn exec``,
as ``ros2 run`` starts it). The simulator waits until the graph is connected; the monitor
prints one status line per second and writes ``metrics.csv``. An agent or the trainer that
dies mid-mission is started again, like ``ros2 launch``'s ``respawn=True`` (``--respawn N``
times each, after a back-off of 0.5 s doubling to 8 s; on by default in execute and train
mode): meanwhile the simulator hovers that UAV (counted in its fallbacks), a restarted
agent gets the current weights at once (transient_local), a restarted trainer resumes from
the mission's latest checkpoint and goes on with its version sequence, and ``summary.json``
records the restarts. Any other node that dies, or one out of restarts (or with
``--no-respawn``), fails the run loudly (its log's tail is shown); Ctrl-C, SIGTERM or
SIGHUP stops every process started here (SIGTERM, then SIGKILL after 30 s), and each node
gets SIGTERM if the launcher itself is killed. SIGTERM, not SIGINT: a node still importing
dies silently, where SIGINT printed a KeyboardInterrupt traceback, and a running node's
rclpy handler shuts it down cleanly either way. The last line printed is ``run folder:
PATH``, also after a failure, which leaves a ``FAILED`` file in the folder.

Every mission has a key (``uav_common.auth``): 32 random bytes in ``RUN/mission.key`` (mode
0600), made here, or ``--key-file PATH``; and a mission id, drawn here or ``--mission-id``.
Weights, actions and transitions carry an HMAC tag under them, and nodes drop what does not
verify. A mission spread over several hosts needs the same key file and mission id on
every host, so ``--nodes`` without all of the nodes requires both flags.

Without ``--domain-id`` a free ROS_DOMAIN_ID is reserved (``domain_coordinator``) and
discovery stays on this host unless ROS_AUTOMATIC_DISCOVERY_RANGE / ROS_STATIC_PEERS say
otherwise; with ``--domain-id`` the caller's discovery settings are kept as they are.

This module is the command line; the mission's config and node command lines are
``uav_bringup.mission``, the processes ``uav_bringup.supervisor``, the figures
``uav_bringup.plotter`` and the printed reports ``uav_bringup.reports``.
"""

import argparse
import contextlib
import datetime
import json
import os
from pathlib import Path
import secrets
import signal
import sys
import time

import uav_agent.one_blas_thread  # noqa: F401,I100  (before numpy: forked agents inherit it)
from uav_agent.baselines import BASELINES  # noqa: I100
from uav_bringup.mission import agents_checkpoint, mission_sections, node_arguments, NODES
from uav_bringup.node_spawn import SPAWN_MODES
from uav_bringup.plotter import Plotter
from uav_bringup.reports import complete_summary, format_results
from uav_bringup.supervisor import RunFailed, Swarm, watch
from uav_common.auth import create_key_file, read_key_file
from uav_common.params import ConfigError, dump_params
from uav_common.registry import add_config_arguments
from uav_relay_sim.episode_metrics import METRIC_KEYS

REPO_ROOT = Path(os.environ.get('UAV_RELAY_MARL_ROOT', '.')).resolve()
DEFAULT_POLICY = REPO_ROOT / 'models' / 'ctde_default.pt'
RESPAWN_DEFAULT = 3


def parse_args(argv):
    """Parse the command line (mode first, as in ``run_swarm.sh train ...``)."""
    parser = argparse.ArgumentParser(prog='run_swarm.sh', description=__doc__.splitlines()[1])
    add_mission_arguments(parser)
    add_config_arguments(parser, 'swarm.action_timeout_s=2')
    add_graph_arguments(parser)
    args = parser.parse_args(argv)
    check_arguments(parser, args)
    return args


def add_mission_arguments(parser):
    """Declare what the mission flies: mode, baseline, sizes, length, seed, checkpoint."""
    parser.add_argument('mode', nargs='?', choices=('train', 'execute', 'baseline'),
                        help='omit for the default mission (ctde_default vs safe_greedy)')
    parser.add_argument('baseline', nargs='?', help=f'baseline name ({", ".join(BASELINES)})')
    parser.add_argument('--uavs', type=int, help='N_U (world.num_uavs)')
    parser.add_argument('--worlds', type=int,
                        help='B worlds per tick (training.num_worlds; default 1, and 16 for the '
                             'default mission)')
    parser.add_argument('--spawn', choices=SPAWN_MODES, default='fork',
                        help='start each node as a fork of this launcher, its modules already '
                             'imported (default), or as a fresh interpreter (exec, what '
                             '"ros2 run" does)')
    parser.add_argument('--steps', type=int, default=100,
                        help='ticks of the mission (default 100): training.total_env_steps '
                             'becomes steps x B')
    parser.add_argument('--seed', type=int, help='seed of the mission (training.seed)')
    parser.add_argument('--checkpoint', type=Path,
                        help=f'execute: the policy to fly (default {DEFAULT_POLICY}); '
                             'train: start from it')


def add_graph_arguments(parser):
    """Declare how the graph runs: domain, nodes, run folder, recording, respawn, the key."""
    parser.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: a free one)')
    parser.add_argument('--nodes', default=','.join(NODES),
                        help=f'which nodes to start here, comma separated ({",".join(NODES)})')
    parser.add_argument('--agents', help='which agent ids to start (default: all), e.g. 0,2')
    parser.add_argument('--run-dir', type=Path, help='run folder (default: runs/<time>-<mode>)')
    parser.add_argument('--record', action='store_true',
                        help='record a bag (rosbag2, MCAP) into RUN/bag')
    parser.add_argument('--viz-world', type=int, default=0, metavar='B',
                        help='which of the B worlds /viz/markers draws (default 0)')
    parser.add_argument('--respawn', type=int, metavar='N',
                        help=f'restart a dead agent or trainer up to N times each (default '
                             f'{RESPAWN_DEFAULT} in execute and train mode, 0 in baseline)')
    parser.add_argument('--no-respawn', dest='respawn', action='store_const', const=0,
                        help='fail the run as soon as any node dies')
    parser.add_argument('--key-file', type=Path,
                        help='the mission key (32 bytes, mode 0600; default: a new one in '
                             'RUN/mission.key); the same file on every host of a mission')
    parser.add_argument('--mission-id',
                        help='the mission id inside every tag (default: a random one); the '
                             'same on every host of a mission')


def check_arguments(parser, args):
    """Refuse what the parser cannot (``parser.error``); ``args.nodes`` becomes a list."""
    if args.mode == 'baseline':
        if args.baseline not in BASELINES:
            parser.error(f'baseline needs a name: one of {", ".join(BASELINES)}')
    elif args.baseline is not None:
        parser.error(f'unexpected argument {args.baseline!r}')
    nodes = [n for n in args.nodes.split(',') if n]
    unknown = sorted(set(nodes) - set(NODES))
    if unknown or not nodes:
        parser.error(f'--nodes: unknown {unknown} (known: {", ".join(NODES)})')
    args.nodes = nodes
    worlds = args.worlds or (16 if args.mode is None else 1)  # as run() will fly
    if not 0 <= args.viz_world < worlds:
        parser.error(f'--viz-world {args.viz_world}: no such world (worlds 0 .. B - 1)')
    for name in ('uavs', 'worlds', 'steps'):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            parser.error(f'--{name} must be >= 1')
    if args.respawn is not None and args.respawn < 0:
        parser.error('--respawn must be >= 0')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        parser.error('--domain-id must be in [0, 232]')
    if args.checkpoint is not None and not args.checkpoint.is_file():
        parser.error(f'--checkpoint {args.checkpoint}: no such file')
    if set(nodes) != set(NODES) and (args.key_file is None or not args.mission_id):
        parser.error(f'--nodes {args.nodes}: a mission on several hosts needs the same '
                     '--key-file and --mission-id on every host')
    if args.key_file is not None:
        try:
            read_key_file(args.key_file)
        except ValueError as error:
            parser.error(f'--key-file: {error}')
        args.key_file = args.key_file.resolve()


def fly(args, mode, run_dir, env, checkpoint=None, baseline=None, plotter=None,
        background_plots=False):
    """
    Run one mission (or training) to its end; return its summary (or None without a sim).

    Its figures are drawn by ``plotter`` (in the background if ``background_plots``), or
    here when no plotter is given.

    :raises RunFailed: if a node dies or the run is interrupted.
    """
    nodes, mission_id, key_file = prepare_run(args, mode, run_dir, checkpoint, baseline)
    swarm = Swarm(run_dir, env, args.spawn)
    print(f'run_swarm: {mode} {baseline or ""} on ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]}, '
          f'mission {mission_id} (key {key_file}): starting {", ".join(nodes)}; logs in '
          f'{run_dir / "logs"}', flush=True)
    launched = time.time()
    try:
        for name, (module, ros_args) in nodes.items():
            swarm.start(name, module, ros_args, show_output=(name == 'monitor'))
        started = time.time()
        respawn = args.respawn
        if respawn is None:
            respawn = RESPAWN_DEFAULT if mode in ('execute', 'train') else 0
        restarts = watch(swarm, nodes, respawn)
    finally:
        swarm.stop()
    exited = time.time()
    if 'sim' not in nodes:
        return None
    summary = complete_summary(run_dir, swarm, restarts, (launched, started, exited))
    (plotter or Plotter()).draw(run_dir, background=background_plots)
    return summary


def prepare_run(args, mode, run_dir, checkpoint, baseline):
    """
    Resolve and write the run's config, make its key if new; return what to start.

    :return: ``(nodes, mission id, key file)``: ``nodes`` as ``node_arguments`` gives them.
    """
    key_file = args.key_file
    mission_id = args.mission_id or secrets.token_hex(8)
    sections = mission_sections(args, mode, checkpoint, key_file or run_dir / 'mission.key',
                                mission_id)
    run_dir.mkdir(parents=True, exist_ok=True)
    if key_file is None:
        key_file = run_dir / 'mission.key'
        if not key_file.exists():  # a rerun into the same folder keeps its key
            create_key_file(key_file)
    config_path = run_dir / 'config.yaml'
    dump_params(sections, config_path, header=f'Resolved config of this swarm run ({mode}).')
    flown = None
    if checkpoint is not None and mode != 'baseline' and 'agents' in args.nodes:
        flown = agents_checkpoint(checkpoint, run_dir)
    nodes = node_arguments(config_path, run_dir, mode, sections, args, checkpoint, baseline,
                           flown)
    return nodes, mission_id, key_file


@contextlib.contextmanager
def ros_domain(domain_id):
    """Yield the domain to use: the one given, or a free one reserved for the run."""
    if domain_id is not None:
        yield domain_id
        return
    import domain_coordinator
    with domain_coordinator.domain_id() as reserved:
        yield reserved


def default_run_dir(args):
    """Return ``<repo>/runs/<time>-<mode>`` (the repository of env.sh, else the cwd)."""
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    return REPO_ROOT / 'runs' / f'{stamp}-{args.mode or "default"}'


def run(args, run_dir):
    """Run what the arguments ask for into ``run_dir``."""
    with ros_domain(args.domain_id) as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
        if args.domain_id is None:  # a domain reserved on this host: stay on this host
            env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
            env.pop('ROS_STATIC_PEERS', None)
        if args.mode is None:  # the default: the same mission, learned vs heuristic
            checkpoint = args.checkpoint or DEFAULT_POLICY
            args.worlds = args.worlds or 16
            plotter = Plotter()
            try:  # the first mission's figures are drawn while the second one flies
                summaries = [('ctde', fly(args, 'execute', run_dir / 'ctde', env, checkpoint,
                                          plotter=plotter, background_plots=True)),
                             ('safe_greedy', fly(args, 'baseline', run_dir / 'safe_greedy',
                                                 env, baseline='safe_greedy',
                                                 plotter=plotter))]
            except KeyboardInterrupt:
                plotter.close(finished=False)  # a stop: nothing started here outlives it
                raise
            finally:
                plotter.close()  # a failed second mission leaves the first one's figures
            (run_dir / 'comparison.json').write_text(json.dumps(
                [{'policy': n, **{k: s[k] for k in METRIC_KEYS}} for n, s in summaries],
                indent=2) + '\n')
        else:
            checkpoint = args.checkpoint
            if args.mode == 'execute' and checkpoint is None:
                checkpoint = DEFAULT_POLICY
            summary = fly(args, args.mode, run_dir, env, checkpoint, args.baseline)
            summaries = [(summary['policy'], summary)] if summary else []
    if summaries:
        print(format_results(summaries))


def main(argv=None):
    """Run; print ``run folder: PATH`` last; exit non-zero if anything failed."""
    args = parse_args(argv)

    def stop(signum, frame):
        raise KeyboardInterrupt
    for number in (signal.SIGTERM, signal.SIGHUP):  # SIGHUP: the ssh session went away
        signal.signal(number, stop)
    # A launcher started in the background by a script inherits SIGINT as ignored.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    run_dir = (args.run_dir.resolve() if args.run_dir else default_run_dir(args))
    status, failure = 0, None
    try:
        run(args, run_dir)
    except ConfigError as error:
        print(f'run_swarm: error: {error}', file=sys.stderr)
        return 2  # nothing was started, no run folder was made
    except RunFailed as error:
        print(f'run_swarm: error: {error}', file=sys.stderr)
        status, failure = 1, f'failed: {error}'
    except KeyboardInterrupt:
        print('run_swarm: stopped; every process it started is stopped', file=sys.stderr)
        status, failure = 130, 'stopped before the end (SIGINT/SIGTERM)'
    if failure is not None and run_dir.exists():
        # Whatever the nodes wrote stays; this marks the folder as not a finished run.
        (run_dir / 'FAILED').write_text(failure + '\n')
    print(f'run folder: {run_dir}')
    return status


if __name__ == '__main__':
    sys.exit(main())
