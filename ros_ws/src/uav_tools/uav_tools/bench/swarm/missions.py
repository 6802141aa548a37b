"""
The missions every part of ``uav_bench swarm`` flies, and how a part reports.

``graph_mission`` (an execute mission through the graph), ``inprocess_world`` (the same
work in this process), ``weight_push`` (a short train mission's push latencies),
``graph_training`` and ``inprocess_training`` (online training either way), ``alternated``
(execute missions of several variants, ABBA) and ``report_part`` (a part's lines, targets
and JSON). Runs go through ``uav_tools.harness.run_logged``; each mission's folder and log
are under the run root.
"""

import csv
import json
import re
import sys
import time

import numpy as np
from uav_common.policy_interface import PolicyView
from uav_common.world_config import load_world_config
from uav_relay_sim.world import RelayWorld
from uav_tools.harness import ab_order, run_logged, verdict, write_json
from uav_trainer.policy_file import GreedyActorPolicy, load_actors

SIZES = (1, 16, 64, 256)
STEPS = {1: 1000, 16: 600, 64: 500, 256: 250}  # 2-5 s of ticks each on 2 cores
QUICK_STEPS = {1: 300, 16: 150, 64: 120, 256: 60}
# The default config's update-to-data ratio (1 update per 16 env steps) and batch (320).
UPDATES_PER_ENV_STEP = 1 / 16
TRAIN_ENV_STEPS = 16_000
LOG_TIME = r'\[(\d+(?:\.\d+)?)\] \[{node}\]: {text}'
NO_KEY = ('--set', "swarm.key_file=''")  # a mission without its key: for this comparison only
COMPILED = {'UAV_WORLD_KERNEL': 'numba'}
"""The environment of a mission on the compiled world."""


def load_policy(checkpoint):
    """Return ``(actors, greedy policy, world config)`` of a policy file."""
    actors, trained_world = load_actors(checkpoint)
    return actors, GreedyActorPolicy(actors), load_world_config(overrides=trained_world)


def steps_for(size, quick):
    """Return the mission ticks S at B = ``size``: a couple of seconds of mission."""
    table = QUICK_STEPS if quick else STEPS
    if size in table:
        return table[size]
    return max(30, round((250 if quick else 1000) / (1 + size / 64)))


def sets(values):
    """Return ``--set key=value`` arguments for a mapping."""
    return [arg for key, value in values.items() for arg in ('--set', f'{key}={value}')]


def log_time(path, node, text):
    """Return the wall time (s) of the first ROS log line of ``node`` starting ``text``."""
    if not path.exists():
        return None
    pattern = re.compile(LOG_TIME.format(node=re.escape(node), text=re.escape(text)))
    match = pattern.search(path.read_text(errors='replace'))
    return float(match.group(1)) if match else None


def swarm_command(mode, run_dir, size, steps, extra=(), tree=None):
    """Return the ``uav_swarm`` command line of one run (of ``tree``: a Baseline, or this)."""
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', mode, *extra, '--worlds',
               str(size), '--steps', str(steps), '--run-dir', str(run_dir)]
    return command if tree is None else tree.command(command)


def steady_ticks_per_s(metrics_path):
    """
    Return the simulator's tick rate after its first metrics window (None if too short).

    The first window (``swarm.metrics_period_s``) holds tick 0, which waits for the agents'
    first actions, and the graph's warm-up; summary.json's ``ticks_per_s`` includes it.
    """
    with open(metrics_path, newline='') as f:
        rows = [(float(r['wall_s']), int(r['tick'])) for r in csv.DictReader(f)
                if r['source'] == 'sim' and r['key'] == 'sim/tick_rate_hz']
    if len(rows) < 3 or rows[-1][0] <= rows[0][0]:
        return None
    return (rows[-1][1] - rows[0][1]) / (rows[-1][0] - rows[0][0])


def graph_mission(root, checkpoint, size, steps, extra=(), name=None, tree=None, env=None):
    """Fly ``steps`` ticks of ``size`` worlds through the graph; return its numbers."""
    name = name or f'execute_b{size}'
    run_dir = root / name
    started, seconds = run_logged(
        swarm_command('execute', run_dir, size, steps,
                      ['--checkpoint', str(checkpoint.resolve()), *extra], tree),
        root / f'{name}.log', cwd=tree and tree.path, env=env)
    summary = json.loads((run_dir / 'summary.json').read_text())
    connected = log_time(run_dir / 'logs' / 'sim.log', 'sim', 'graph connected')
    return {'ticks': summary['ticks'], 'ticks_per_s': summary['ticks_per_s'],
            'env_steps_per_s': summary['ticks_per_s'] * size,
            'tick_ms_p50': summary['tick_ms_p50'], 'tick_ms_p99': summary['tick_ms_p99'],
            'wall_s': summary['wall_s'], 'launcher_s': seconds,
            'startup_s': connected - started if connected else None,
            'steady_ticks_per_s': steady_ticks_per_s(run_dir / 'metrics.csv'),
            'fallbacks': summary['fallbacks'], 'late_actions': summary['late_actions'],
            'tick_phases_ms': summary.get('tick_phases_ms')}


def inprocess_world(policy, world_config, size, steps, seed=0, warmup=5):
    """Step ``size`` worlds ``steps`` times with the greedy actors; return env-steps/s."""
    world = RelayWorld(world_config, size)
    current = world.reset(seed, world_ids=np.arange(size))
    for tick in range(warmup + steps):
        if tick == warmup:
            start = time.perf_counter()
        actions = policy(PolicyView(current.observations, current.action_mask,
                                    world.snapshot()))
        step = world.step(np.asarray(actions))
        done = step.terminated | step.truncated
        current = world.reset_worlds(done) if done.any() else step
    return steps * size / (time.perf_counter() - start)


def weight_push(root, quick, extra=(), name='weights', tree=None):
    """Run one short train mission; return the push latencies (ms) of versions >= 2."""
    # A light learner (small B and batch), so that versions come while the mission flies.
    size, steps = 2, (300 if quick else 1000)
    settings = {'training.learning_starts': 64, 'learner.batch_size': 32,
                'swarm.weights_every_updates': 10}
    run_dir = root / name
    run_logged(swarm_command('train', run_dir, size, steps, [*sets(settings), *extra], tree),
               root / f'{name}.log', cwd=tree and tree.path)
    with open(run_dir / 'weights.csv', newline='') as f:
        published = {int(r['version']): float(r['published_wall_s']) for r in csv.DictReader(f)}
    seen = json.loads((run_dir / 'summary.json').read_text())['version_first_seen']
    latencies = [(float(seen[str(v)]) - t) * 1e3 for v, t in sorted(published.items())
                 if v >= 2 and str(v) in seen]
    return latencies, {'worlds': size, 'steps': steps, **settings,
                       'published': len(published), 'flown': len(latencies)}


def config_arguments(configs):
    """Return ``--config PATH`` arguments for parameter files."""
    return [arg for path in configs for arg in ('--config', str(path))]


def graph_training(root, size, steps, settings, name='train_graph', tree=None, configs=()):
    """Train through the graph; return (numbers) with the ticks-to-last-update wall."""
    run_dir = root / name
    extra = [*config_arguments(configs), *sets(settings)]
    _, seconds = run_logged(swarm_command('train', run_dir, size, steps, extra, tree),
                            root / f'{name}.log', cwd=tree and tree.path)
    logs = run_dir / 'logs'
    connected = log_time(logs / 'sim.log', 'sim', 'graph connected')
    done = log_time(logs / 'trainer.log', 'trainer', 'training done')
    match = re.search(r'training done: (\d+) env steps, (\d+) updates',
                      (logs / 'trainer.log').read_text(errors='replace'))
    summary = json.loads((run_dir / 'summary.json').read_text())
    return {'wall_s': done - connected if connected and done else None,
            'ticks_s': summary['wall_s'], 'total_s': seconds,
            'updates': int(match.group(2)) if match else None,
            'env_steps': summary['env_steps']}


def training_budget(size, quick):
    """
    Return (mission ticks, --set settings) of the online-training comparison at B = size.

    The same learning settings on both sides; no checkpoint before the end on either.
    """
    steps = (TRAIN_ENV_STEPS // 4 if quick else TRAIN_ENV_STEPS) // size
    return steps, {'training.learning_starts': 2000,
                   'training.update_to_data_ratio': UPDATES_PER_ENV_STEP,
                   'training.checkpoint_every': 10 * size * steps}


def inprocess_training(root, size, steps, settings, name='train_inprocess', configs=()):
    """Train in-process (``uav_train``) at the same budget; return its numbers."""
    run_dir = root / name
    total = size * steps
    command = [sys.executable, '-m', 'uav_trainer.uav_train', '--run-dir', str(run_dir),
               *config_arguments(configs),
               *sets({'training.total_env_steps': total, 'training.num_worlds': size,
                      **settings, 'training.eval_every': 10 * total,
                      'training.eval_episodes': 1})]
    _, seconds = run_logged(command, root / f'{name}.log')
    with open(run_dir / 'metrics.csv', newline='') as f:
        last = list(csv.DictReader(f))[-1]
    return {'wall_s': float(last['wall_s']), 'total_s': seconds,
            'updates': int(float(last['train/updates'])), 'env_steps': int(last['env_steps'])}


def alternated(root, checkpoint, size, pairs, quick, variants, part):
    """
    Fly B = ``size`` execute missions of every variant, alternated ``pairs`` times (ABBA).

    :param variants: ``{label: (environment variables, extra uav_swarm arguments)}``.
    :returns: ``{label: [graph_mission's numbers, one per pair]}``.
    """
    steps = steps_for(size, quick)
    runs = {label: [] for label in variants}
    for pair in range(pairs):
        for label, (env, extra) in ab_order(pair, variants.items()):
            mission = graph_mission(root, checkpoint, size, steps, extra=extra, env=env,
                                    name=f'{part}_b{size}_{label}_{pair}')
            runs[label].append(mission)
            print(f'{part}: B={size} {label}, run {pair + 1}/{pairs}: '
                  f'{mission["ticks_per_s"]:,.0f} ticks/s, '
                  f'{mission["env_steps_per_s"]:,.0f} env-steps/s', flush=True)
    return runs


def report_part(args, name, result, targets, lines):
    """Print one part's lines and target verdicts; write ``{name: result, targets}``."""
    for item in targets.values():
        lines.append(f'target {item["target"]}: {item["value"]:,.3f} -> '
                     f'{verdict(item["met"])}')
    print('\n'.join(lines))
    write_json(args.json, {name: result, 'targets': targets})
    return 0
