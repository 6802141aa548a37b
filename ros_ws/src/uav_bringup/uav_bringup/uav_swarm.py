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
"""

import argparse
import contextlib
import dataclasses
import datetime
import functools
import json
import os
from pathlib import Path
import re
import secrets
import signal
import subprocess
import sys
import time

import uav_agent.one_blas_thread  # noqa: F401,I100  (before numpy: forked agents inherit it)
from uav_agent.baselines import BASELINES  # noqa: I100
from uav_bringup.node_spawn import (fork_call, spawn_exec, spawn_fork, SPAWN_MODES,
                                    stop_signals_held)
from uav_common import fastdds_shm
from uav_common.auth import create_key_file, read_key_file
from uav_common.node_lifecycle import (CANNOT_PROGRESS, cannot_progress_reason,
                                       CANNOT_PROGRESS_TEXT, READY_TEXT, STACKS_SIGNAL,
                                       teardown_hung, TEARDOWN_LIMIT_S)
from uav_common.params import ConfigError, dump_params
from uav_common.registry import add_config_arguments, resolve_sections
from uav_relay_sim.episode_metrics import METRIC_KEYS
from uav_relay_sim.tick_phases import format_summary
import yaml

NODES = ('sim', 'agents', 'trainer', 'monitor')
MODULES = {'sim': 'uav_relay_sim.sim_node', 'recorder': 'uav_recorder.recorder_node',
           'agent': 'uav_agent.agent_node',
           'trainer': 'uav_trainer.trainer_node', 'monitor': 'uav_bringup.monitor_node'}
REPO_ROOT = Path(os.environ.get('UAV_RELAY_MARL_ROOT', '.')).resolve()
DEFAULT_POLICY = REPO_ROOT / 'models' / 'ctde_default.pt'
STOP_TIMEOUT_S = 30.0  # a trainer saving a big replay on its way out needs time
STACKS_WAIT_S = 0.5  # for a node's stacks (STACKS_SIGNAL) to reach its log before SIGKILL
WATCH_PERIOD_S = 0.05  # how often the launcher looks for exited nodes (a finished sim)
RESPAWN_DEFAULT = 3
BACKOFF_S = (0.5, 8.0)  # first wait before a restart, and the longest


class RunFailed(RuntimeError):
    """A node died or the run could not start; the message says which and why."""


def parse_args(argv):
    """Parse the command line (mode first, as in ``run_swarm.sh train ...``)."""
    parser = argparse.ArgumentParser(prog='run_swarm.sh', description=__doc__.splitlines()[1])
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
    add_config_arguments(parser, 'swarm.action_timeout_s=2')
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
    args = parser.parse_args(argv)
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
    return args


def yaml_value(value):
    """Return ``value`` as YAML flow text that reads back as the same value."""
    return yaml.safe_dump(value, default_flow_style=True, width=1000).strip().removesuffix(
        '...').strip()


def checkpoint_actors(checkpoint):
    """
    Return ``(meta, trained world, published)`` of the actors in ``--checkpoint``, read once.

    ``published`` is whether the file carries the published policy agents read (a policy
    file, a training checkpoint since v3). An older training checkpoint carries none: its
    actors are read by the trainer's reader then (torch, only for such a file).

    :raises ConfigError: naming the file, if it holds no actors of ours.
    """
    try:
        stat = os.stat(checkpoint)
    except OSError as error:
        raise ConfigError(f'--checkpoint {checkpoint}: {error}') from None
    return _checkpoint_actors(checkpoint, stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=4)
def _checkpoint_actors(checkpoint, mtime_ns, size):
    """``checkpoint_actors`` of one version of a file (a checkpoint's replay is large)."""
    del mtime_ns, size  # the cache's key only
    from uav_agent.policy_format import NoPolicy, read_policy  # no torch in the launcher
    try:
        try:
            meta, _, world = read_policy(checkpoint)
            return meta, world, True
        except NoPolicy:
            from uav_trainer.policy_file import read_actors
            meta, _, world = read_actors(checkpoint)
            return meta, world, False
    except (OSError, ValueError, KeyError) as error:
        raise ConfigError(f'--checkpoint {checkpoint}: {error}') from None


def agents_checkpoint(checkpoint, run_dir):
    """
    Return the file the agents fly: ``checkpoint``, or its exported policy when it has none.

    A training checkpoint older than v3 carries no published policy: its actors are
    written to ``RUN/flown_policy.pt`` (``uav_trainer.policy_file.export_policy``).
    """
    if checkpoint_actors(checkpoint)[2]:
        return checkpoint
    from uav_trainer.policy_file import export_policy
    path = run_dir / 'flown_policy.pt'
    export_policy(checkpoint, path)
    return path


def mission_sections(args, mode, checkpoint, key_file=None, mission_id=None):
    """Resolve the run's config: files, then the flags, then ``--set`` overrides."""
    overrides = []
    if key_file is not None:  # the path goes into config.yaml, the key never does
        overrides += [f'swarm.key_file={yaml_value(str(key_file))}',
                      f'swarm.mission_id={yaml_value(mission_id)}']
    actors, base = None, None
    if mode == 'execute' and checkpoint is not None:
        actors, trained_world, _ = checkpoint_actors(checkpoint)
        # Fly it in the world it was trained in, as uav_evaluate does: that world is the
        # layer under the files, the scenario and the flags.
        base = {'world': trained_world}
    for flag, key in (('uavs', 'world.num_uavs'), ('seed', 'training.seed')):
        if getattr(args, flag) is not None:
            overrides.append(f'{key}={getattr(args, flag)}')
    # A mission flies one world per tick unless told: the files' training.num_worlds is the
    # in-process trainer's batch, not the graph's.
    overrides.append(f'training.num_worlds={args.worlds or 1}')
    sections = resolve_sections(args.config, overrides + args.set, scenario=args.scenario,
                                base=base)
    # One budget: a mission (and an online training run) is --steps ticks of B worlds.
    training = sections['training']
    sections['training'] = dataclasses.replace(
        training, total_env_steps=args.steps * training.num_worlds)
    wc = sections['world']
    if actors is not None and (actors['num_agents'], actors['obs_dim']) != (
            wc.num_uavs, wc.obs_dim):
        raise ConfigError(f'--checkpoint {checkpoint}: actors for {actors["num_agents"]} UAVs '
                          f'with {actors["obs_dim"]} inputs do not fit a world of '
                          f'{wc.num_uavs} UAVs with {wc.obs_dim}')
    return sections


PIDS_FILE = Path('logs') / 'pids.json'
SHM_FILE = Path('logs') / 'shm_segments.json'


def node_pids(run_dir):
    """Return ``{node name: pid}`` of a run's node processes (the latest of a restarted one)."""
    path = Path(run_dir) / PIDS_FILE
    return json.loads(path.read_text()) if path.exists() else {}


class Swarm:
    """The processes of one run: started, watched, stopped together."""

    def __init__(self, run_dir, env, spawn='fork'):
        """Keep logs under ``run_dir/logs``; start processes with ``env``, by ``spawn``."""
        self.run_dir = Path(run_dir)
        self.env = env
        self.spawn = {'fork': spawn_fork, 'exec': spawn_exec}[spawn]
        self.processes = {}
        # Fast DDS shared-memory segments ({node, pid, segment}) of every life of a node,
        # and those a dead one left behind that were removed here (fastdds_shm).
        self.segments, self.removed_segments = [], []
        self.exits = {}  # name -> exit status of its last life at the stop (< 0: a signal)
        self.teardown_hung = []  # names whose DDS teardown hung (they exited 1: finished)
        self._hung_pids = set()  # their processes
        self._unseen = {}  # pid -> name: started, its segment not read yet
        (self.run_dir / 'logs').mkdir(parents=True, exist_ok=True)

    def start(self, name, module, ros_args, show_output=False):
        """Start node process ``name``: ``module`` with ``--ros-args ...`` (node_spawn)."""
        # A restarted node appends to the log of its previous life.
        previous = self.processes.get(name)
        if previous is not None:
            previous.log.close()
        log = open(self.run_dir / 'logs' / f'{name}.log', 'ab' if previous else 'wb')
        with stop_signals_held():  # a stop now arrives once the node is recorded
            process = self.spawn(name, module, ros_args, self.env, log, show_output)
            process.log = log
            self.processes[name] = process
            self._unseen[process.pid] = name
        pids = self.run_dir / PIDS_FILE  # which process is which node
        pids.with_suffix('.tmp').write_text(json.dumps(
            {n: p.pid for n, p in self.processes.items()}, indent=2) + '\n')
        pids.with_suffix('.tmp').replace(pids)
        return process

    def log_tail(self, name, lines=15):
        """Return the last lines of a node's log."""
        path = self.run_dir / 'logs' / f'{name}.log'
        text = path.read_text(errors='replace') if path.exists() else ''
        return '\n'.join(text.splitlines()[-lines:])

    def died(self, allowed_exits=()):
        """Return ``{name: status}`` of the exited processes (but finished ``allowed_exits``)."""
        return {name: process.returncode for name, process in self.processes.items()
                if process.poll() is not None
                and not (name in allowed_exits and self.finished(name))}

    def finished(self, name):
        """
        Return True if node ``name`` exited 0, or 1 because its DDS teardown hung.

        A node whose teardown hangs ends itself with 1 (``node_lifecycle.TEARDOWN_LIMIT_S``),
        after everything it keeps was written: its work is done. It is named once, on stderr
        and in ``teardown_hung``.
        """
        process = self.processes[name]
        status = process.poll()
        if status == 1 and process.pid not in self._hung_pids and teardown_hung(
                self.log_tail(name, lines=200)):
            self._hung_pids.add(process.pid)
            self.teardown_hung.append(name)
            print(f'run_swarm: {name} ended itself (exit 1) after its DDS teardown hung for '
                  f'{TEARDOWN_LIMIT_S} s (rclpy / Fast DDS; everything it keeps was written '
                  "before; its threads' stacks are at the end of its log)", file=sys.stderr,
                  flush=True)
        return status == 0 or process.pid in self._hung_pids

    def note_segments(self):
        """Read which shared-memory segment each running node made (once per process)."""
        for pid, name in list(self._unseen.items()):
            process = self.processes[name]
            if process.pid != pid or process.poll() is not None:
                del self._unseen[pid]  # gone before it was read: the pid may be another's
                continue
            owned = fastdds_shm.owned_segments(pid)  # alive and unreaped: the pid is its own
            self.segments += [{'node': name, 'pid': pid, 'segment': segment}
                              for segment in sorted(owned)]
            if owned:
                del self._unseen[pid]

    def remove_left_segments(self):
        """Remove the segments of exited nodes that they left (SIGKILL); write the record."""
        for entry in self.segments:
            process = self.processes[entry['node']]
            exited = process.pid != entry['pid'] or process.poll() is not None
            if not exited or entry in self.removed_segments:
                continue
            try:
                if fastdds_shm.remove_left_behind(entry['segment']):
                    self.removed_segments.append(entry)
            except OSError as error:  # one unreadable segment must not stop the others
                print(f'run_swarm: could not remove {entry["node"]}\'s shared-memory '
                      f'segment {entry["segment"]}: {error}', file=sys.stderr, flush=True)
        path = self.run_dir / SHM_FILE
        path.with_suffix('.tmp').write_text(json.dumps(
            {'segments': self.segments, 'removed': self.removed_segments,
             'exits': self.exits}, indent=2) + '\n')
        path.with_suffix('.tmp').replace(path)

    def failure(self, name, status, why=''):
        """Return the RunFailed of a dead node: its status and its log's tail."""
        return RunFailed(f'{name} exited with status {status}{why}; last lines of '
                         f'{self.run_dir / "logs" / (name + ".log")}:\n{self.log_tail(name)}')

    def stop(self, names=None):
        """SIGTERM the named (default: all) process groups; SIGKILL what is left after 30 s."""
        chosen = {n: p for n, p in self.processes.items() if names is None or n in names}
        # A second Ctrl-C or SIGTERM must not cut the stop short and leave orphans.
        handlers = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT,
                                                                  signal.SIGTERM)}
        try:
            self._stop(chosen)
        finally:
            for number, handler in handlers.items():
                signal.signal(number, handler)

    def _stop(self, chosen):
        self.note_segments()
        for process in chosen.values():
            if process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGTERM)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for name, process in chosen.items():
            try:
                process.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                print(f'run_swarm: {name} did not stop within {STOP_TIMEOUT_S:.0f} s of SIGTERM;'
                      " killing it (its threads' stacks are at the end of its log, if it got"
                      ' as far as start_node)', file=sys.stderr, flush=True)
                with contextlib.suppress(ProcessLookupError):
                    os.kill(process.pid, STACKS_SIGNAL)  # faulthandler prints, it goes on
                    time.sleep(STACKS_WAIT_S)
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait()
            process.log.close()
            self.exits[name] = process.returncode
            self.finished(name)  # names a hung teardown
        self.remove_left_segments()


def node_arguments(config_path, run_dir, mode, sections, args, checkpoint, baseline,
                   flown=None):
    """
    Return ``{process name: (module, ros args)}`` of the nodes this host starts.

    Agents start from ``flown`` (``agents_checkpoint``; ``checkpoint`` if None), a trainer
    from ``checkpoint``.
    """
    flown = checkpoint if flown is None else flown
    common = ['--params-file', str(config_path)]
    wc = sections['world']
    chosen = {}
    if args.record:
        chosen['recorder'] = (MODULES['recorder'], ['-r', '__node:=recorder', *common,
                                                    '-p', f'bag:={run_dir / "bag"}'])
    if 'sim' in args.nodes:
        chosen['sim'] = (MODULES['sim'], ['-r', '__node:=sim', *common, '-p', f'mode:={mode}',
                                          '-p', f'run_dir:={run_dir}',
                                          '-p', f'record:={str(args.record).lower()}',
                                          '-p', f'viz_world:={args.viz_world}'])
    if 'agents' in args.nodes:
        ids = range(wc.num_uavs) if not args.agents else [int(i) for i in args.agents.split(',')]
        for i in ids:
            if not 0 <= i < wc.num_uavs:
                raise ConfigError(f'--agents: {i} is outside [0, {wc.num_uavs})')
            extra = ['-p', f'agent_id:={i}', '-p', f'mode:={mode}']
            if mode == 'baseline':
                extra += ['-p', f'policy:={baseline}']
            elif flown is not None:
                extra += ['-p', f'checkpoint:={Path(flown).resolve()}']
            chosen[f'agent_{i}'] = (MODULES['agent'], ['-r', f'__ns:=/uav_{i}', '-r',
                                                       '__node:=agent', *common, *extra])
    if 'trainer' in args.nodes and mode == 'train':
        extra = ['-p', f'run_dir:={run_dir}']
        if checkpoint is not None:
            extra += ['-p', f'checkpoint:={Path(checkpoint).resolve()}']
        chosen['trainer'] = (MODULES['trainer'], ['-r', '__node:=trainer', *common, *extra])
    if 'monitor' in args.nodes:
        chosen['monitor'] = (MODULES['monitor'], [
            '-r', '__node:=monitor', *common, '-p', f'run_dir:={run_dir}',
            '-p', f'mission_steps:={sections["training"].mission_ticks}'])
    return chosen


def respawn_arguments(name, ros_args, run_dir, mission_over):
    """
    Return the ros args of a node started again: a trainer resumes this mission.

    A trainer goes on from the run's ``checkpoints/latest.pt`` (``resume``) when there is
    one, else from what it started from; after the simulator has finished it only pays
    what it owes and writes its results (``mission_over``).
    """
    if name != 'trainer':
        return ros_args
    latest = run_dir / 'checkpoints' / 'latest.pt'
    arguments = []
    pairs = iter(ros_args)
    for argument in pairs:
        if argument == '-p':
            value = next(pairs)
            if latest.exists() and value.startswith('checkpoint:='):
                continue
            arguments += [argument, value]
        else:
            arguments.append(argument)
    if latest.exists():
        arguments += ['-p', f'checkpoint:={latest}', '-p', 'resume:=true']
    if mission_over:
        arguments += ['-p', 'mission_over:=true']
    return arguments


def watch(swarm, nodes, respawn):
    """
    Wait until the simulator and the trainer (if started here) finished; restart the dead.

    An agent or the trainer that dies is started again after a back-off, up to ``respawn``
    times each; any other death, or one more, raises RunFailed.

    :return: ``{name: restarts}`` of the nodes started again.
    """
    finishing = {'sim', 'trainer'} & set(nodes)
    restartable = {n for n in nodes if n.startswith('agent_') or n == 'trainer'}
    restarts, due = {}, {}
    while True:
        swarm.note_segments()
        for name, status in swarm.died(allowed_exits=finishing).items():
            if name in due:
                continue
            used = restarts.get(name, 0)
            if status == CANNOT_PROGRESS:  # started again, it would wait the same way
                raise RunFailed(f'{name}: {CANNOT_PROGRESS_TEXT}'
                                f'{cannot_progress_reason(swarm.log_tail(name, 200))} '
                                f'(its log: {swarm.run_dir / "logs" / (name + ".log")})')
            if name not in restartable or used >= respawn:
                raise swarm.failure(name, status, f' after {used} restarts' if used else '')
            wait = min(BACKOFF_S[0] * 2 ** used, BACKOFF_S[1])
            restarts[name] = used + 1
            print(f'run_swarm: {name} exited with status {status}; starting it again in '
                  f'{wait:.1f} s (restart {used + 1} of {respawn})', flush=True)
            due[name] = time.monotonic() + wait
            swarm.remove_left_segments()  # a respawn loop must not pile them up
        for name in [n for n, at in due.items() if at <= time.monotonic()]:
            del due[name]
            module, ros_args = nodes[name]
            over = 'sim' in nodes and swarm.finished('sim')
            swarm.start(name, module, respawn_arguments(name, ros_args, swarm.run_dir, over))
        done = [n for n in finishing if swarm.finished(n)]
        if finishing and len(done) == len(finishing) and not due:
            return restarts
        time.sleep(WATCH_PERIOD_S)


def draw_plots(run_dir):
    """Draw a mission's PNGs and GIF (``uav_bringup.mission_plots``); False if it cannot."""
    try:
        from uav_bringup.mission_plots import plot_mission
        plot_mission(run_dir)
    except (OSError, ValueError, KeyError) as error:
        print(f'run_swarm: no plots: {error}', file=sys.stderr, flush=True)
        return False
    return True


class Plotter:
    """
    Draws each mission's figures: at once, or in a forked child while the next one flies.

    The default job flies two missions; drawing the first one's figures (matplotlib's import
    included, about 3 s on two cores) in a child of this single-threaded launcher overlaps
    them with the second mission. The child then stays, matplotlib imported, and draws every
    later mission's figures too (``draw`` sends it the folder through a pipe): the second
    mission's are drawn without a second import (about 1 s on two cores). ``close`` ends the
    pipe and waits for the child (or, after a failure or a stop, ends it), so none outlives
    the launcher.
    """

    def __init__(self):
        """Start with no child."""
        self.children = []
        self.requests = None  # the write end of the drawing child's pipe, while it lives

    def draw(self, run_dir, background=False):
        """Draw ``run_dir``'s figures: by the drawing child if there is one or ``background``."""
        if self.requests is None and background:
            read_end, write_end = os.pipe()
            with stop_signals_held():  # as Swarm.start: a stop must not be lost in the fork
                self.children.append(fork_call(lambda: draw_requests(read_end, write_end),
                                               'plots'))
            os.close(read_end)
            self.requests = os.fdopen(write_end, 'w')
        if self.requests is None:
            draw_plots(run_dir)
            return
        try:
            self.requests.write(json.dumps(str(Path(run_dir).resolve())) + '\n')
            self.requests.flush()
        except BrokenPipeError:  # the child died (its output says why): draw here instead
            with contextlib.suppress(OSError):
                self.requests.close()
            self.requests = None
            draw_plots(run_dir)

    def close(self, finished=True):
        """Wait for every child (``finished``), or SIGTERM them first; reap them all."""
        if self.requests is not None:
            with contextlib.suppress(OSError):  # a child that died: its output says why
                self.requests.close()  # the end of the requests: the child exits when done
            self.requests = None
        for child in self.children:
            if not finished and child.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(child.pid, signal.SIGTERM)
            child.wait()
        self.children = []


def draw_requests(read_end, write_end):
    """In the drawing child: draw the figures of each folder read from the pipe, to its end."""
    os.close(write_end)  # the fork's copy: held here, the pipe would never end
    failed = False
    with os.fdopen(read_end) as requests:
        for line in requests:  # a JSON string a line: a folder's name may hold a newline
            failed |= not draw_plots(Path(json.loads(line)))
    return 1 if failed else 0


def fly(args, mode, run_dir, env, checkpoint=None, baseline=None, plotter=None,
        background_plots=False):
    """
    Run one mission (or training) to its end; return its summary (or None without a sim).

    Its figures are drawn by ``plotter`` (in the background if ``background_plots``), or
    here when no plotter is given.

    :raises RunFailed: if a node dies or the run is interrupted.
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
    swarm = Swarm(run_dir, env, args.spawn)
    nodes = node_arguments(config_path, run_dir, mode, sections, args, checkpoint, baseline,
                           flown)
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
    summary = json.loads((run_dir / 'summary.json').read_text())
    summary['restarts'] = restarts
    summary['shm_segments_removed'] = len(swarm.removed_segments)
    summary['exits'] = swarm.exits  # 0 for a clean stop; -11 would be a crash on the way out
    summary['teardown_hung'] = swarm.teardown_hung  # exited 1 by stop_node's watchdog
    summary['phases_s'] = mission_phases(run_dir / 'logs', launched, started,
                                         summary.get('phases', {}), exited)
    print(format_phases(summary['phases_s']), flush=True)
    if summary.get('tick_phases_ms'):
        print("run_swarm: a tick's phases (medians, the simulator's wall / CPU ms): "
              + format_summary(summary['tick_phases_ms']), flush=True)
    (run_dir / 'summary.json.tmp').write_text(json.dumps(summary, indent=2) + '\n')
    (run_dir / 'summary.json.tmp').replace(run_dir / 'summary.json')
    (plotter or Plotter()).draw(run_dir, background=background_plots)
    return summary


READY_LINE = re.compile(r'^\[\w+\] \[(\d+(?:\.\d+)?)\] \[[^\]]*\]: '
                        + re.escape(READY_TEXT) + '$', re.MULTILINE)


def mission_phases(log_dir, launched, started, sim_phases, exited):
    """
    Return the phases of a mission, in s since launch (wall clock), and the spans between.

    Processes started; every node ready (the last one's "node ready" log line, first start
    only); graph connected, first tick (tick 0's observations out), last tick (its step
    done), from the simulator; every process exited.
    """
    ready = []
    for log in Path(log_dir).glob('*.log'):
        match = READY_LINE.search(log.read_text(errors='replace'))
        if match:
            ready.append(float(match.group(1)))
    at = {'processes_started': started, 'nodes_ready': max(ready) if ready else None,
          **{k: sim_phases.get(k) for k in ('graph_connected', 'first_tick', 'last_tick')},
          'all_exited': exited}
    phases = {f'{k}_s': (round(v - launched, 3) if v is not None else None)
              for k, v in at.items()}
    if at['first_tick'] is not None and at['last_tick'] is not None:
        phases['launch_to_first_tick_s'] = phases['first_tick_s']
        phases['ticks_s'] = round(at['last_tick'] - at['first_tick'], 3)
        phases['last_tick_to_exit_s'] = round(exited - at['last_tick'], 3)
    return phases


def format_phases(phases):
    """Return the launcher's one line about where a mission's wall time went."""
    def show(key):
        value = phases.get(key)
        return '-' if value is None else f'{value:.1f} s'
    return (f'run_swarm: launch -> processes started {show("processes_started_s")} -> nodes '
            f'ready {show("nodes_ready_s")} -> graph connected {show("graph_connected_s")} '
            f'-> first tick {show("first_tick_s")}; ticks {show("ticks_s")}; last tick -> '
            f'all exited {show("last_tick_to_exit_s")}')


def format_results(summaries):
    """Return the missions' metrics side by side (mean +- 95 % CI)."""
    keys = ('throughput_mbps', 'collision_rate', 'collision_penalty', 'jammer_distance_m',
            'global_reward', 'ticks_per_s', 'fallbacks')
    header = ['policy', *keys]
    rows = []
    for name, summary in summaries:
        cells = [name]
        for key in keys:
            value = summary[key]
            if isinstance(value, dict):
                ci = value['ci95']
                cells.append(f'{value["mean"]:.4g}' + (f' +- {ci:.2g}' if ci is not None else ''))
            else:
                cells.append(f'{value:.4g}')
        rows.append(cells)
    widths = [max(len(r[i]) for r in [header] + rows) for i in range(len(header))]
    lines = ['  '.join(c.ljust(w) for c, w in zip(r, widths)) for r in [header] + rows]
    lines.insert(1, '  '.join('-' * w for w in widths))
    return '\n'.join(lines)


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
