"""
A mission's configuration and its nodes' command lines, resolved before anything starts.

``mission_sections`` lays the files, the scenario, the flags and ``--set`` over the world
a checkpoint was trained in; ``node_arguments`` gives every node this host starts its module
and ``--ros-args``. A checkpoint is read once (``checkpoint_actors``); one that carries no
published policy (a training checkpoint before v3) is flown from its exported policy
(``agents_checkpoint``).
"""

import dataclasses
import functools
import os
from pathlib import Path

from uav_common.params import ConfigError
from uav_common.registry import resolve_sections
from uav_common.scenarios import model_misfit, trained_layer
import yaml

NODES = ('sim', 'agents', 'trainer', 'monitor')
MODULES = {'sim': 'uav_relay_sim.sim_node', 'recorder': 'uav_recorder.recorder_node',
           'agent': 'uav_agent.agent_node',
           'trainer': 'uav_trainer.trainer_node', 'monitor': 'uav_bringup.monitor_node'}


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
        # Fly it in the world it was trained in, as uav_evaluate does: that world (with a
        # scenario named, its observation layout only) is the layer under the files, the
        # scenario and the flags.
        base = trained_layer(trained_world, args.scenario)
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
    misfit = actors is not None and model_misfit(
        actors['num_agents'], actors['obs_dim'], actors['num_actions'], wc)
    if misfit:
        raise ConfigError(f'--checkpoint {checkpoint}: the model does not fit this world '
                          f'({misfit})')
    return sections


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
