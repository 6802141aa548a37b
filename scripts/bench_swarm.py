#!/usr/bin/env python3
"""
Benchmark the swarm through the ROS 2 graph against the same work in-process.

    python scripts/bench_swarm.py --json runs/bench_swarm.json [--quick]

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
weight push; markers: <= 10 % of the B = 1 tick rate with a subscriber; issue 14's for
this 2-core machine: B = 1 >= 400 ticks/s with p99 <= 5 ms, B = 64 >= 20,000 and B = 256 >=
60,000 env-steps/s, graph / in-process at B = 256 >= 0.6, the start-up ones of 7. and, with
``--baseline``, recording cost, weight push and online training within 10 % of REF's) are
checked and written with the numbers.
"""

import argparse
import csv
import json
import os
from pathlib import Path
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch
from uav_common.policy_interface import PolicyView
from uav_common.swarm_config import SwarmConfig
from uav_common.world_config import load_world_config
from uav_relay_sim.tick_phases import format_summary
from uav_relay_sim.world import RelayWorld
from uav_trainer.policy_file import GreedyActorPolicy, load_actors

SIZES = (1, 16, 64, 256)
STEPS = {1: 1000, 16: 600, 64: 500, 256: 250}  # 2-5 s of ticks each on 2 cores
QUICK_STEPS = {1: 300, 16: 150, 64: 120, 256: 60}
RUN_TIMEOUT_S = 300
# The default config's update-to-data ratio (1 update per 16 env steps) and batch (320).
UPDATES_PER_ENV_STEP = 1 / 16
TRAIN_ENV_STEPS = 16_000
LOG_TIME = r'\[(\d+(?:\.\d+)?)\] \[{node}\]: {text}'
REPO = Path(__file__).resolve().parent.parent


class BenchError(RuntimeError):
    """A run failed; the message names it and shows its log's tail."""


def steps_for(size, quick):
    """Return the mission ticks S at B = ``size``: a couple of seconds of mission."""
    table = QUICK_STEPS if quick else STEPS
    if size in table:
        return table[size]
    return max(30, round((250 if quick else 1000) / (1 + size / 64)))


def sets(values):
    """Return ``--set key=value`` arguments for a mapping."""
    return [arg for key, value in values.items() for arg in ('--set', f'{key}={value}')]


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


NO_KEY = ('--set', "swarm.key_file=''")  # a mission without its key: for this comparison only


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


def tagging_ms(actors, world_config):
    """Return the in-process cost (ms) of tagging and checking each control-plane message."""
    import secrets
    from rclpy.serialization import serialize_message
    from uav_agent.policy_weights import weights_message
    from uav_agent.actor import architecture_name
    from uav_common.auth import MissionKey
    from uav_common.swarm_messages import action_message, transition_message
    from uav_msgs.msg import Action, PolicyWeights, Transition
    key = MissionKey(secrets.token_bytes(32), 'bench')
    wc = world_config
    weights = weights_message(0, 2, architecture_name(actors.hidden), actors.obs_dim,
                              actors.num_actions,
                              {k: v.numpy() for k, v in actors.agent_tensors(0).items()})
    world = RelayWorld(wc, 1)
    before = world.reset(0)
    step = world.step(np.zeros((1, wc.num_uavs), np.int64))
    transition = transition_message(0, {
        'state': before.state, 'observations': before.observations,
        'actions': step.info['applied_actions'], 'global_reward': step.global_reward,
        'individual_rewards': step.individual_rewards,
        'global_terms': step.info['global_terms'],
        'individual_terms': step.info['individual_terms'], 'next_state': step.state,
        'next_observations': step.observations, 'next_action_mask': step.action_mask,
        'terminated': step.terminated, 'truncated': step.truncated,
        'policy_versions': np.zeros(wc.num_uavs, np.uint64)}, 0.0)
    action = action_message(0, 0, np.zeros(1), 2, 0.0, 'ctde', 0.0)
    result = {}
    for name, message, msg_type in (('weights', weights, PolicyWeights),
                                    ('action', action, Action),
                                    ('transition', transition, Transition)):
        signed = key.sign(message)
        result[f'{name}_bytes'] = len(signed)
        result[f'{name}_serialize_ms'] = per_call_ms(lambda m=message: serialize_message(m), 200)
        result[f'{name}_sign_ms'] = per_call_ms(lambda m=message: key.sign(m), 200)
        result[f'{name}_check_ms'] = per_call_ms(lambda s=signed, t=msg_type: key.check(s, t),
                                                 200)
    # An agent's action as it is sent now (CDR from numpy, tagged) against the message built
    # and serialized by rclpy first; the tag now against the one-shot HMAC it used to be.
    import hmac
    from uav_common.auth import sign_serialized
    from uav_common.swarm_messages import action_bytes
    chosen = np.zeros(1, np.int64)
    result['action_message_sign_ms'] = per_call_ms(
        lambda: key.sign(action_message(0, 0, chosen, 2, 0.0, 'ctde', 0.0)), 2000)
    result['action_bytes_sign_ms'] = per_call_ms(
        lambda: sign_serialized(key, action_bytes(0, 0, chosen, 2, 0.0, 'ctde', 0.0), Action),
        2000)
    signed, prefix = key.sign(action), key._prefix + b'uav_msgs/msg/Action\0'
    result['action_tag_ms'] = per_call_ms(lambda: key.tag('uav_msgs/msg/Action', signed), 2000)
    result['action_one_shot_tag_ms'] = per_call_ms(
        lambda: hmac.digest(key._secret, b''.join((prefix, signed[:4], signed[36:])),
                            'sha256'), 2000)
    # The tag as it was before the two sha256 states: a copy of an hmac.HMAC that had taken
    # the key and the prefix (the same bytes).
    base = hmac.new(key._secret, prefix, 'sha256')

    def hmac_copy_tag():
        mac = base.copy()
        mac.update(signed[:4])
        mac.update(signed[36:])
        return mac.digest()
    assert hmac_copy_tag() == key.tag('uav_msgs/msg/Action', signed)
    result['action_hmac_copy_tag_ms'] = per_call_ms(hmac_copy_tag, 2000)
    # Both again with the caches flushed before each call (a 32 MB array summed): an agent
    # tags one action a tick, after six other processes have had the two cores.
    flush = np.ones(4 << 20).sum
    result['action_tag_cold_ms'] = per_call_ms(
        lambda: key.tag('uav_msgs/msg/Action', signed), 300, before=flush)
    result['action_hmac_copy_tag_cold_ms'] = per_call_ms(hmac_copy_tag, 300, before=flush)
    # A push: the trainer tags N agents' weights, each agent checks its own.
    result['push_ms'] = (wc.num_uavs * (result['weights_sign_ms']
                                        - result['weights_serialize_ms'])
                         + result['weights_check_ms'])
    return result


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


def auth_cost(root, checkpoint, actors, world_config, pairs, quick):
    """Measure B = 1 missions and weight pushes with and without the key, side by side."""
    steps = steps_for(1, quick)
    runs = {'with': [], 'without': []}
    sim_cpu = {'with': [], 'without': []}  # the simulator's CPU ms per tick (median)
    for pair in range(pairs):
        # ABBA: the order flips every pair, so that neither side always runs first.
        order = (('with', ()), ('without', NO_KEY))
        for label, extra in (order if pair % 2 == 0 else order[::-1]):
            mission = graph_mission(root, checkpoint, 1, steps, extra,
                                    name=f'auth_{label}_{pair}')
            runs[label].append(mission['ticks_per_s'])
            phases = mission['tick_phases_ms'] or {}  # None: a mission too short to time
            if 'tick' in phases:
                sim_cpu[label].append(phases['tick']['cpu_ms_p50'])
            print(f'auth: B=1 {label} key, run {pair + 1}/{pairs}: '
                  f'{mission["ticks_per_s"]:,.0f} ticks/s', flush=True)
    pushes = {}
    for label, extra in (('with', ()), ('without', NO_KEY)):
        latencies, _ = weight_push(root, quick, extra, name=f'auth_weights_{label}')
        pushes[label] = statistics.median(latencies) if latencies else None
    with_key, without = statistics.median(runs['with']), statistics.median(runs['without'])
    tagging = tagging_ms(actors, world_config)
    pair_median, pair_ci = paired_ratio_ci(runs['with'], runs['without'])
    return {'b1_ticks_per_s_with_key': runs['with'], 'b1_ticks_per_s_without_key':
            runs['without'], 'b1_tick_rate_ratio': with_key / without,
            'b1_pair_ratios': [a / b for a, b in zip(runs['with'], runs['without'])],
            'b1_tick_rate_ratio_ci95': median_ratio_ci(runs['with'], runs['without']),
            'b1_pair_ratio_median': pair_median, 'b1_pair_ratio_ci95': pair_ci,
            'push_latency_ms_with_key': pushes['with'],
            'push_latency_ms_without_key': pushes['without'], 'tagging': tagging,
            'b1_sim_cpu_ms_per_tick_with_key': sim_cpu['with'],
            'b1_sim_cpu_ms_per_tick_without_key': sim_cpu['without'],
            'b1_sim_cpu_ratio': (statistics.median(sim_cpu['with'])
                                 / statistics.median(sim_cpu['without'])
                                 if sim_cpu['with'] and sim_cpu['without'] else None),
            'b1_sim_cpu_ratio_ci95': median_ratio_ci(sim_cpu['with'], sim_cpu['without']),
            'steps': steps, 'pairs': pairs}


def alternated(root, checkpoint, size, pairs, quick, variants, part):
    """
    Fly B = ``size`` execute missions of every variant, alternated ``pairs`` times (ABBA).

    :param variants: ``{label: (environment variables, extra uav_swarm arguments)}``.
    :returns: ``{label: [graph_mission's numbers, one per pair]}``.
    """
    steps = steps_for(size, quick)
    runs = {label: [] for label in variants}
    for pair in range(pairs):
        order = list(variants.items())
        for label, (env, extra) in (order if pair % 2 == 0 else order[::-1]):
            mission = graph_mission(root, checkpoint, size, steps, extra=extra, env=env,
                                    name=f'{part}_b{size}_{label}_{pair}')
            runs[label].append(mission)
            print(f'{part}: B={size} {label}, run {pair + 1}/{pairs}: '
                  f'{mission["ticks_per_s"]:,.0f} ticks/s, '
                  f'{mission["env_steps_per_s"]:,.0f} env-steps/s', flush=True)
    return runs


def threads_cost(root, checkpoint, size, pairs, quick):
    """Fly the compiled world at B = ``size`` on its default threads and on one, alternated."""
    compiled = {'UAV_WORLD_KERNEL': 'numba'}
    missions = alternated(root, checkpoint, size, pairs, quick, {
        'default': (compiled, ()), 'one': ({**compiled, 'UAV_WORLD_THREADS': '1'}, ())},
        'threads')
    runs = {label: [m['ticks_per_s'] for m in values] for label, values in missions.items()}
    medians = {label: statistics.median(values) for label, values in runs.items()}
    threads = RelayWorld(load_world_config(), size, kernel='numba').threads
    return {'size': size, 'steps': steps_for(size, quick), 'pairs': pairs,
            'default_threads': threads,
            'ticks_per_s_default': runs['default'], 'ticks_per_s_one_thread': runs['one'],
            'env_steps_per_s_default_median': medians['default'] * size,
            'env_steps_per_s_one_thread_median': medians['one'] * size,
            'ratio_default_vs_one': medians['default'] / medians['one'],
            'pair_ratios': [a / b for a, b in zip(runs['default'], runs['one'])]}


def sched_cost(root, checkpoint, sizes, pairs, quick, train_worlds):
    """
    Fly the agents, trainer and recorder under SCHED_BATCH and under SCHED_OTHER.

    Alternated per B, both on the compiled world (as the graph part's figures are quoted);
    per B the ticks/s of every run, the median of the pair ratios batch / normal with its
    interval over whole pairs, and the simulator's median phases (the observations' wall
    time is where a preempted simulator shows). Then a recorded B = 64 mission, the online
    training and the weight push under each policy, alternated.
    """
    compiled = {'UAV_WORLD_KERNEL': 'numba'}
    result = {'pairs': pairs, 'sizes': {}}
    for size in sizes:
        missions = alternated(root, checkpoint, size, pairs, quick, {
            policy: (compiled, ('--set', f'swarm.scheduling={policy}'))
            for policy in ('batch', 'normal')}, 'sched')
        rates = {label: [m['ticks_per_s'] for m in values] for label, values in missions.items()}
        median, interval = paired_ratio_ci(rates['batch'], rates['normal'])
        phases = {}  # median over the runs that timed their phases (a short one may not)
        for label, values in missions.items():
            timed = [m['tick_phases_ms'] for m in values if m.get('tick_phases_ms')]
            if timed:
                phases[label] = {phase: statistics.median(t[phase]['wall_ms_p50'] for t in timed)
                                 for phase in timed[0]}
        result['sizes'][str(size)] = {
            'steps': steps_for(size, quick),
            'ticks_per_s_batch': rates['batch'], 'ticks_per_s_normal': rates['normal'],
            'env_steps_per_s_batch_median': statistics.median(rates['batch']) * size,
            'env_steps_per_s_normal_median': statistics.median(rates['normal']) * size,
            'pair_ratio_median': median, 'pair_ratio_ci95': interval,
            'phase_wall_ms_p50': phases}
    # The recorder yields too: a recorded B = 64 mission under each policy.
    recorded = alternated(root, checkpoint, 64, pairs, quick, {
        policy: (compiled, ('--record', '--set', f'swarm.scheduling={policy}'))
        for policy in ('batch', 'normal')}, 'sched_record')
    rates = {label: [m['ticks_per_s'] for m in values] for label, values in recorded.items()}
    result['recorded_b64'] = {
        'ticks_per_s_batch': rates['batch'], 'ticks_per_s_normal': rates['normal'],
        'tick_ms_p50_batch': [m['tick_ms_p50'] for m in recorded['batch']],
        'tick_ms_p50_normal': [m['tick_ms_p50'] for m in recorded['normal']],
        'pair_ratio': paired_ratio_ci(rates['batch'], rates['normal'])}
    # What else the policy could slow: online training and the weight push.
    steps, settings = training_budget(train_worlds, quick)
    training = {'batch': [], 'normal': []}
    push = {'batch': [], 'normal': []}
    for pair in range(pairs):
        for policy in (('batch', 'normal') if pair % 2 == 0 else ('normal', 'batch')):
            run = graph_training(root, train_worlds, steps,
                                 {**settings, 'swarm.scheduling': policy},
                                 name=f'sched_train_{policy}_{pair}')
            training[policy].append(run['wall_s'])
            latencies, _ = weight_push(root, quick, name=f'sched_weights_{policy}_{pair}',
                                       extra=('--set', f'swarm.scheduling={policy}'))
            push[policy].append(statistics.median(latencies) if latencies else None)
            print(f'sched: training B={train_worlds} {policy}, run {pair + 1}/{pairs}: '
                  f'{run["wall_s"] or float("nan"):.1f} s connected -> last update; weight push '
                  f'{push[policy][-1] or float("nan"):.0f} ms', flush=True)
    timed = [(a, b) for a, b in zip(training['batch'], training['normal']) if a and b]
    result['training'] = {
        'num_worlds': train_worlds, 'mission_steps': steps,
        'wall_s_batch': training['batch'], 'wall_s_normal': training['normal'],
        'pair_ratio': paired_ratio_ci(*zip(*timed)) if timed else (None, None),
        'weight_push_ms_batch': push['batch'], 'weight_push_ms_normal': push['normal']}
    return result


def report_sched(args, result):
    """Print and write what ``--only sched`` measured."""
    for size, row in result['sizes'].items():
        interval = row['pair_ratio_ci95']
        phases = row['phase_wall_ms_p50']
        print(f'bench_swarm: B={size} SCHED_BATCH '
              f'{row["env_steps_per_s_batch_median"]:,.0f} env-steps/s (median), default '
              f'policy {row["env_steps_per_s_normal_median"]:,.0f}; pair ratio '
              f'{row["pair_ratio_median"]:.2f}x'
              + (f' (95 % {interval[0]:.2f}-{interval[1]:.2f})' if interval else '')
              + ''.join(f'; {label} phases '
                        + ', '.join(f'{k} {v:.2f}' for k, v in values.items())
                        for label, values in phases.items()))
    recorded = result['recorded_b64']
    ratio, interval = recorded['pair_ratio']
    print(f'bench_swarm: recorded B=64 SCHED_BATCH / default policy: pair ratio {ratio:.2f}x'
          + (f' (95 % {interval[0]:.2f}-{interval[1]:.2f})' if interval else '')
          + '; tick p50 ms batch ' + ', '.join(f'{v:.2f}' for v in recorded['tick_ms_p50_batch'])
          + ', default ' + ', '.join(f'{v:.2f}' for v in recorded['tick_ms_p50_normal']))
    training = result['training']
    ratio, interval = training['pair_ratio']
    print(f'bench_swarm: online training B={training["num_worlds"]} connected -> last update, '
          f'SCHED_BATCH / default policy: pair ratio '
          + (f'{ratio:.2f}x' if ratio is not None else '? (a run without its timing)')
          + (f' (95 % {interval[0]:.2f}-{interval[1]:.2f})' if interval else '')
          + '; weight push median ms batch '
          + ', '.join(f'{v:.0f}' for v in training['weight_push_ms_batch'] if v is not None)
          + ', default ' + ', '.join(f'{v:.0f}' for v in training['weight_push_ms_normal']
                                     if v is not None))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({'sched': result}, indent=2) + '\n')
    return 0


def report_threads(args, result):
    """Print and write what ``--only threads`` measured."""
    print(f'bench_swarm: B={result["size"]} on {result["default_threads"]} world threads: '
          f'{result["env_steps_per_s_default_median"]:,.0f} env-steps/s (median), on one: '
          f'{result["env_steps_per_s_one_thread_median"]:,.0f}; ratio '
          f'{result["ratio_default_vs_one"]:.2f}x (pairs '
          + ', '.join(f'{r:.2f}' for r in result['pair_ratios']) + ')')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({'threads': result}, indent=2) + '\n')
    return 0


VIZ_SUBSCRIBER = """
import sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from visualization_msgs.msg import MarkerArray
from uav_common import graph
rclpy.init()
node = rclpy.create_node('viz_viewer')
count = [0, 0]
def take(data):
    count[0] += 1
    count[1] += len(data)
node.create_subscription(MarkerArray, '/viz/markers', take,
                         graph.qos_profile('viz/markers', 'reader'), raw=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print(count[0], count[1], flush=True)
"""


def viz_cost(root, checkpoint, world_config, pairs, quick):
    """Measure B = 1 missions with and without a /viz/markers subscriber, side by side."""
    import domain_coordinator
    import os
    import signal
    from uav_relay_sim.viz_markers import markers_message
    steps = steps_for(1, quick)
    runs, received = {'with': [], 'without': []}, []
    with domain_coordinator.domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        for pair in range(pairs):
            for label in (('without', 'with') if pair % 2 == 0 else ('with', 'without')):
                viewer = None
                if label == 'with':
                    viewer = subprocess.Popen([sys.executable, '-c', VIZ_SUBSCRIBER], env=env,
                                              stdout=subprocess.PIPE, text=True)
                    time.sleep(3.0)  # its imports and discovery, before the mission starts
                try:
                    mission = graph_mission(root, checkpoint, 1, steps,
                                            ('--domain-id', str(domain)),
                                            name=f'viz_{label}_{pair}')
                finally:
                    if viewer is not None:
                        viewer.send_signal(signal.SIGINT)
                        out, _ = viewer.communicate(timeout=30)
                        received.append([int(v) for v in out.split()[:2]] or [0, 0])
                runs[label].append(mission['ticks_per_s'])
                print(f'viz: B=1 {label} a subscriber, run {pair + 1}/{pairs}: '
                      f'{mission["ticks_per_s"]:,.0f} ticks/s', flush=True)
    world = RelayWorld(world_config, 1)
    world.reset(0)
    step = world.step(np.zeros((1, world_config.num_uavs), dtype=np.int64))
    snapshot = world.snapshot()
    build_ms = per_call_ms(lambda: markers_message(snapshot, 0, world_config, 1.0, step.info),
                           300)
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray
    message = deserialize_message(markers_message(snapshot, 0, world_config, 1.0, step.info),
                                  MarkerArray)
    rclpy_ms = per_call_ms(lambda: serialize_message(message), 100)
    count_us = subscription_count_us()
    with_sub, without = statistics.median(runs['with']), statistics.median(runs['without'])
    return {'b1_ticks_per_s_with_subscriber': runs['with'],
            'b1_ticks_per_s_without_subscriber': runs['without'],
            'b1_tick_rate_ratio': with_sub / without,
            'messages_received': [r[0] for r in received],
            'bytes_per_message': (received[0][1] / max(received[0][0], 1)) if received else None,
            'build_ms': build_ms, 'rclpy_serialize_ms': rclpy_ms,
            'idle_check_us': count_us, 'idle_check_share_of_tick':
                count_us * 1e-6 * without, 'steps': steps, 'pairs': pairs}


def subscription_count_us(repeats=2000):
    """Return the cost of one ``Publisher.get_subscription_count`` (the idle check), in us."""
    import rclpy
    from visualization_msgs.msg import MarkerArray
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=0)
    try:
        node = rclpy.create_node('viz_idle_check', context=context)
        publisher = node.create_publisher(MarkerArray, '/bench/viz_idle_check', 10)
        start = time.perf_counter()
        for _ in range(repeats):
            publisher.get_subscription_count()
        seconds = time.perf_counter() - start
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return seconds / repeats * 1e6


def viz_targets(viz):
    """Return the markers target: <= 10 % of the B = 1 tick rate with a subscriber."""
    ratio = viz['b1_tick_rate_ratio']
    return {'viz_b1_tick_rate': {'target': 'B=1 tick rate with a /viz/markers subscriber '
                                           '>= 0.90x without', 'value': ratio,
                                 'met': ratio >= 0.90}}


def viz_lines(viz):
    """Return the printed lines of the markers measurement."""
    return [f'viz: B=1 ticks/s with a /viz/markers subscriber '
            f'{[round(v) for v in viz["b1_ticks_per_s_with_subscriber"]]}, without '
            f'{[round(v) for v in viz["b1_ticks_per_s_without_subscriber"]]}: median ratio '
            f'{viz["b1_tick_rate_ratio"]:.3f} (messages received per mission: '
            f'{viz["messages_received"]})',
            f'viz: one MarkerArray {viz["build_ms"]:.3f} ms to build as CDR here '
            f'(rclpy would take {viz["rclpy_serialize_ms"]:.3f} ms only to serialize it); '
            f'nobody subscribed: {viz["idle_check_us"]:.1f} us a tick '
            f'({100 * viz["idle_check_share_of_tick"]:.2f} % of a B = 1 tick)']


def report_viz(args, viz):
    """Print and write the markers part alone (``--only viz``)."""
    return report_part(args, 'viz', viz, viz_targets(viz), viz_lines(viz))


STARTUPS = {'fork': (('--spawn', 'fork'), {}), 'exec': (('--spawn', 'exec'), {}),
            'fork, compiled world': (('--spawn', 'fork'), {'UAV_WORLD_KERNEL': 'numba'})}
"""The launches compared: forked nodes (the default), exec'ed ones, and forked ones whose
world steps with the compiled kernel instead of the numpy reference (what numba's import
and cache load cost a short mission)."""


def startup_cost(root, pairs, baseline=None):
    """
    Run the default mission in each way of ``STARTUPS``, the order rotated each run.

    With ``baseline`` (a ``Baseline`` tree), its ``scripts/run_swarm.sh`` is one more way
    (``'fork, <commit>'``, its defaults), in the same rotation.
    """
    launches = dict(STARTUPS)
    if baseline is not None:
        launches[f'fork, {baseline.commit}'] = (('--spawn', 'fork'), {})
    runs = {name: [] for name in launches}
    # Set up first (a build after an edit is not start-up): run_swarm.sh checks it anew.
    run_logged([str(REPO / 'scripts' / 'setup.sh')], root / 'startup_setup.log')
    names = list(launches)
    for pair in range(pairs):
        for name in names[pair % len(names):] + names[:pair % len(names)]:
            arguments, env = launches[name]
            tag = f'startup_{name.replace(", ", "_").replace(" ", "_")}_{pair}'
            run_dir = root / tag
            tree = baseline if name not in STARTUPS else None
            script = (tree.path if tree else REPO) / 'scripts' / 'run_swarm.sh'
            command = [str(script), *arguments, '--run-dir', str(run_dir)]
            if tree:
                command = [*tree.clean_env(), *command]
            _, seconds = run_logged(command, root / f'{tag}.log', env=env)
            phases = [json.loads((run_dir / mission / 'summary.json').read_text())['phases_s']
                      for mission in ('ctde', 'safe_greedy')]
            runs[name].append({
                'wall_s': seconds,
                'launch_to_first_tick_s': [p['launch_to_first_tick_s'] for p in phases],
                'last_tick_to_exit_s': [p['last_tick_to_exit_s'] for p in phases]})
            print(f'startup: {name}, run {pair + 1}/{pairs}: {seconds:.1f} s wall, '
                  f'first tick {runs[name][-1]["launch_to_first_tick_s"]} s, exit '
                  f'{runs[name][-1]["last_tick_to_exit_s"]} s', flush=True)
    medians = {name: {key: statistics.median(
        value for run in runs[name] for value in np.atleast_1d(run[key]))
        for key in ('wall_s', 'launch_to_first_tick_s', 'last_tick_to_exit_s')}
        for name in launches}
    result = {'runs': runs, 'median': medians, 'pairs': pairs,
              'wall_ratio_fork_to_exec': medians['fork']['wall_s'] / medians['exec']['wall_s'],
              'wall_ratio_compiled_to_numpy_world': (medians['fork, compiled world']['wall_s']
                                                     / medians['fork']['wall_s'])}
    if baseline is not None:
        result['baseline'] = baseline.commit
        result['wall_ratio_this_to_baseline'] = (
            medians['fork']['wall_s'] / medians[f'fork, {baseline.commit}']['wall_s'])
    return result


def startup_targets(startup):
    """Return the start-up targets of the default (forked) launch."""
    fork = startup['median']['fork']
    return {
        'startup_wall_s': {'target': 'run_swarm.sh (both missions) <= 12 s',
                           'value': fork['wall_s'], 'met': bool(fork['wall_s'] <= 12)},
        'startup_first_tick_s': {'target': 'launch -> first tick <= 3 s',
                                 'value': fork['launch_to_first_tick_s'],
                                 'met': bool(fork['launch_to_first_tick_s'] <= 3)},
        'startup_exit_s': {'target': 'last tick -> all exited <= 1 s',
                           'value': fork['last_tick_to_exit_s'],
                           'met': bool(fork['last_tick_to_exit_s'] <= 1)},
    }


def startup_lines(startup):
    """Return the printed lines of the start-up measurement."""
    lines = []
    for name, m in startup['median'].items():
        lines.append(f'startup: {name}: median run_swarm.sh {m["wall_s"]:.2f} s, '
                     f'launch -> first tick {m["launch_to_first_tick_s"]:.2f} s, last tick -> '
                     f'all exited {m["last_tick_to_exit_s"]:.2f} s ({startup["pairs"]} runs)')
    lines.append(f'startup: wall fork / exec {startup["wall_ratio_fork_to_exec"]:.3f}')
    if 'wall_ratio_compiled_to_numpy_world' in startup:
        lines.append('startup: wall compiled / numpy world '
                     f'{startup["wall_ratio_compiled_to_numpy_world"]:.3f}')
    if 'wall_ratio_this_to_baseline' in startup:
        lines.append(f'startup: wall this / {startup["baseline"]} '
                     f'{startup["wall_ratio_this_to_baseline"]:.3f}')
    return lines


def training_cost(root, configs, size, env_steps, pairs):
    """
    Online training through the graph against ``uav_train``, alternated, at one budget.

    Each pair trains once each way with the same parameter files, B, budget and seed, the
    order flipping every pair (part 4's settings otherwise: checkpoints only at the end, a
    one-episode evaluation in-process). The simulator paces itself on the trainer as
    shipped (``swarm.trainer_lag_ticks``). Returns every run and the per-pair ratios.
    """
    steps = env_steps // size
    settings = {'training.checkpoint_every': 10 * size * steps}
    runs = []
    for pair in range(pairs):
        run = {}
        for way in (('graph', 'inprocess') if pair % 2 == 0 else ('inprocess', 'graph')):
            name = f'training_{way}_{pair}'
            if way == 'graph':
                run[way] = graph_training(root, size, steps, settings, name, configs=configs)
            else:
                run[way] = inprocess_training(root, size, steps, settings, name, configs)
            print(f'training pair {pair + 1}/{pairs}, {way}: {run[way]["wall_s"]:.1f} s, '
                  f'{run[way]["updates"]} updates', flush=True)
        run['ratio'] = run['graph']['wall_s'] / run['inprocess']['wall_s']
        runs.append(run)
    ratios = [r['ratio'] for r in runs]
    return {'configs': [str(c) for c in configs], 'num_worlds': size,
            'env_steps': size * steps, 'runs': runs, 'ratios': ratios,
            'median_ratio': statistics.median(ratios)}


def report_training(args, training):
    """Print and write the training part alone (``--only training``)."""
    configs = ', '.join(training['configs']) or 'the defaults'
    lines = [f'online training, graph / in-process wall at B = {training["num_worlds"]}, '
             f'{training["env_steps"]:,} env steps ({configs}): pairs '
             + ', '.join(f'{r:.2f}' for r in training['ratios'])
             + f'; median {training["median_ratio"]:.2f}']
    targets = {'training_ratio': {'target': 'graph / in-process wall <= 1.3',
                                  'value': training['median_ratio'],
                                  'met': training['median_ratio'] <= 1.3}}
    return report_part(args, 'training', training, targets, lines)


def report_startup(args, startup):
    """Print and write the start-up part alone (``--only startup``)."""
    return report_part(args, 'startup', startup, startup_targets(startup),
                       startup_lines(startup))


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


class Baseline:
    """
    Another commit of this repository, checked out and built beside this one (part 8).

    ``git worktree add`` puts REF in ``path``; its ``.venv`` is this checkout's (so the two
    must pin the same packages: refused otherwise), and its own ``scripts/setup.sh`` builds
    its ``ros_ws``. Its runs start from a clean environment that sources its
    ``scripts/env.sh``, so its nodes import its code only.
    """

    def __init__(self, ref, root):
        """Check ``ref`` out under ``root`` and build it (a few minutes the first time)."""
        self.ref, self.path = ref, root / 'baseline_tree'
        git = ['git', '-C', str(REPO)]
        self.commit = subprocess.run([*git, 'rev-parse', '--short', ref], check=True,
                                     capture_output=True, text=True).stdout.strip()
        for pinned in ('requirements/requirements.txt', 'requirements/constraints.txt'):
            theirs = subprocess.run([*git, 'show', f'{ref}:{pinned}'], check=True,
                                    capture_output=True).stdout
            if theirs != (REPO / pinned).read_bytes():
                raise BenchError(f'--baseline {ref}: its {pinned} differs from this '
                                 "checkout's; the two cannot share .venv")
        run_logged([*git, 'worktree', 'add', '--detach', '--force', str(self.path), ref],
                   root / 'baseline_worktree.log')
        (self.path / '.venv').symlink_to(REPO / '.venv')
        run_logged([str(self.path / 'scripts' / 'setup.sh')], root / 'baseline_setup.log',
                   timeout=1200)

    @staticmethod
    def clean_env():
        """Return the ``env -i ...`` prefix its commands run under (none of this checkout's)."""
        return ['env', '-i', f'HOME={Path.home()}', 'PATH=/usr/local/bin:/usr/bin:/bin',
                f'LANG={os.environ.get("LANG", "C.UTF-8")}']

    def command(self, command):
        """Return ``command`` (``sys.executable -m ...``) run in this tree's environment."""
        return [*self.clean_env(), 'bash', '-c', 'source scripts/env.sh && exec python "$@"',
                'bash', *command[1:]]

    def remove(self):
        """Remove the worktree (its build goes with it)."""
        subprocess.run(['git', '-C', str(REPO), 'worktree', 'remove', '--force',
                        str(self.path)], capture_output=True)


BASELINE_SIZES = (1, 64)


def baseline_cost(root, checkpoint, ref, pairs, quick):
    """
    Measure this checkout against commit ``ref`` side by side, alternated (ABBA).

    Per pair and tree: execute missions at B = 1 and 64, B = 64 recorded (``--record``), a
    weight-push train run (part 3) and online training through the graph (part 4's
    settings). Returns the runs, the medians and the ratios this / baseline.
    """
    baseline = Baseline(ref, root)
    trees = {'this': None, 'baseline': baseline}
    runs = {name: [] for name in trees}
    size = 64
    steps = (TRAIN_ENV_STEPS // 4 if quick else TRAIN_ENV_STEPS) // size
    settings = {'training.learning_starts': 2000,
                'training.update_to_data_ratio': UPDATES_PER_ENV_STEP,
                'training.checkpoint_every': 10 * size * steps}
    try:
        for pair in range(pairs):
            for name in (('this', 'baseline') if pair % 2 == 0 else ('baseline', 'this')):
                tree, run = trees[name], {}
                for worlds in BASELINE_SIZES:
                    run[f'b{worlds}_ticks_per_s'] = graph_mission(
                        root, checkpoint, worlds, steps_for(worlds, quick),
                        name=f'{name}_b{worlds}_{pair}', tree=tree)['ticks_per_s']
                recorded = graph_mission(root, checkpoint, 64, steps_for(64, quick),
                                         extra=['--record'], name=f'{name}_b64_record_{pair}',
                                         tree=tree)
                run['b64_recorded_ticks_per_s'] = recorded['ticks_per_s']
                latencies, _ = weight_push(root, quick, name=f'{name}_weights_{pair}',
                                           tree=tree)
                run['weight_push_ms'] = statistics.median(latencies) if latencies else None
                run['training_wall_s'] = graph_training(
                    root, size, steps, settings, name=f'{name}_train_{pair}',
                    tree=tree)['wall_s']
                runs[name].append(run)
                print(f'baseline: {name} ({baseline.commit if tree else "HEAD"}), pair '
                      f'{pair + 1}/{pairs}: ' + ', '.join(
                          f'{k} {v:.1f}' for k, v in run.items() if v is not None),
                      flush=True)
    finally:
        baseline.remove()

    def median(values):
        values = [v for v in values if v is not None]  # e.g. no weight version >= 2 flown
        return statistics.median(values) if values else None
    medians = {name: {key: median(r[key] for r in rs) for key in rs[0]}
               for name, rs in runs.items()}
    for m in medians.values():  # the recording's cost: recorded B = 64 over unrecorded
        m['recording_ratio'] = m['b64_recorded_ticks_per_s'] / m['b64_ticks_per_s']
    ratios = {key: (medians['this'][key] / medians['baseline'][key]
                    if medians['this'][key] and medians['baseline'][key] else None)
              for key in medians['this']}
    return {'ref': ref, 'commit': baseline.commit, 'pairs': pairs, 'runs': runs,
            'median': medians, 'ratio_this_to_baseline': ratios}


def baseline_lines(result):
    """Return the printed lines of the baseline comparison."""
    lines = [f'baseline: this checkout against {result["ref"]} ({result["commit"]}), '
             f'medians of {result["pairs"]} alternated runs each:']
    for key, ratio in result['ratio_this_to_baseline'].items():
        this, base = result['median']['this'][key], result['median']['baseline'][key]
        text = (f'{this:10.3f} vs {base:10.3f}: {ratio:.3f}x' if ratio is not None
                else f'{this} vs {base}: -')
        lines.append(f'  {key:26s} {text}')
    return lines


def baseline_targets(result):
    """Return issue 14's "nothing else slows down" checks (within 10 % of the baseline)."""
    ratio = result['ratio_this_to_baseline']

    def met(value, good):
        return None if value is None else bool(good(value))
    return {
        'recording_cost': {'target': 'recorded / unrecorded B = 64 tick rate within 10 % of '
                                     "the baseline's", 'value': ratio['recording_ratio'],
                           'met': met(ratio['recording_ratio'], lambda v: v >= 0.9)},
        'weight_push': {'target': "weight-push latency <= 1.1x the baseline's",
                        'value': ratio['weight_push_ms'],
                        'met': met(ratio['weight_push_ms'], lambda v: v <= 1.1)},
        'online_training': {'target': "online training wall <= 1.1x the baseline's",
                            'value': ratio['training_wall_s'],
                            'met': met(ratio['training_wall_s'], lambda v: v <= 1.1)},
    }


def report_baseline(args, result):
    """Print and write the baseline part alone (``--only baseline``)."""
    return report_part(args, 'baseline', result, baseline_targets(result),
                       baseline_lines(result))


def report_graph(args, result):
    """Print and write what ``--only graph`` measured, with issue 14's tick targets."""
    result['targets'] = graph_targets(result)
    result['settings'] = {'quick': args.quick, 'checkpoint': str(args.checkpoint),
                          'world_kernel': os.environ.get('UAV_WORLD_KERNEL', 'numpy')}
    for value in result['targets'].values():
        met = {None: 'not measured', True: 'met', False: 'MISSED'}[value['met']]
        shown = '-' if value['value'] is None else f'{value["value"]:,.2f}'
        print(f'bench_swarm: {value["target"]}: {shown}: {met}')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + '\n')
    return 0


def target(text, value, good):
    """One target: its text, the value measured and whether it was met (None: not measured)."""
    return {'target': text, 'value': value, 'met': None if value is None else bool(good(value))}


def graph_targets(result):
    """Return the targets of the graph's ticks (parts 1 and 2)."""
    ticks, p99 = result['ticks_per_s'].get('1'), result['tick_ms_p99'].get('1')
    env64 = result['env_steps_per_s'].get('64')
    env256 = result['env_steps_per_s'].get('256')
    inproc256 = result['inprocess_env_steps_per_s'].get('256')
    ratio256 = env256 / inproc256 if env256 and inproc256 else None
    return {
        'b1_ticks_per_s': target('B=1 >= 250 ticks/s', ticks, lambda v: v >= 250),
        'b1_tick_ms_p99': target('B=1 p99 tick <= 10 ms', p99, lambda v: v <= 10),
        'b64_env_steps_per_s': target('B=64 >= 10,000 env-steps/s', env64,
                                      lambda v: v >= 10_000),
        # Issue 14's, for this 2-core machine.
        'b1_ticks_per_s_14': target('B=1 >= 400 ticks/s', ticks, lambda v: v >= 400),
        'b1_tick_ms_p99_14': target('B=1 p99 tick <= 5 ms', p99, lambda v: v <= 5),
        'b64_env_steps_per_s_14': target('B=64 >= 20,000 env-steps/s', env64,
                                         lambda v: v >= 20_000),
        'b256_env_steps_per_s_14': target('B=256 >= 60,000 env-steps/s', env256,
                                          lambda v: v >= 60_000),
        'b256_graph_ratio_14': target('graph / in-process at B=256 >= 0.6', ratio256,
                                      lambda v: v >= 0.6),
    }


def check_targets(result):
    """Return each target with its value and whether it was met (None: not measured)."""
    return {
        **graph_targets(result),
        'training_ratio': target('online training wall <= 1.5x in-process',
                                 result['training']['ratio'], lambda v: v <= 1.5),
        **auth_targets(result['auth']),
        **startup_targets(result['startup']),
        **(baseline_targets(result['baseline']) if 'baseline' in result else {}),
    }


def auth_targets(auth):
    """Return the authentication targets: <= 5 % of the B = 1 tick rate, <= 2 ms a push."""
    ratio, push = auth['b1_tick_rate_ratio'], auth['tagging']['push_ms']
    return {
        'auth_b1_tick_rate': {'target': 'B=1 tick rate with the key >= 0.95x without',
                              'value': ratio, 'met': bool(ratio >= 0.95)},
        'auth_push_ms': {'target': 'tagging + checking a weight push <= 2 ms',
                         'value': push, 'met': bool(push <= 2.0)},
    }


def auth_lines(auth):
    """Return the printed lines of the authentication measurement."""
    tagging = auth['tagging']
    lines = [f'auth: B=1 ticks/s with the key {auth["b1_ticks_per_s_with_key"]}, without '
             f'{auth["b1_ticks_per_s_without_key"]}: median ratio '
             f'{auth["b1_tick_rate_ratio"]:.3f}']
    if auth.get('b1_tick_rate_ratio_ci95'):
        low, high = auth['b1_tick_rate_ratio_ci95']
        lines.append(f'auth: 95 % bootstrap interval of the ratio {low:.3f}-{high:.3f}; per '
                     'pair ' + ', '.join(f'{r:.3f}' for r in auth['b1_pair_ratios']))
    if auth.get('b1_pair_ratio_ci95'):
        low, high = auth['b1_pair_ratio_ci95']
        lines.append(f'auth: median of the {len(auth["b1_pair_ratios"])} pair ratios '
                     f'{auth["b1_pair_ratio_median"]:.3f} (95 % bootstrap interval over the '
                     f'pairs {low:.3f}-{high:.3f}): 0.95 '
                     + ('is below the interval: the <= 5 % cost is shown beyond the noise'
                        if low >= 0.95 else 'is inside the interval: not shown beyond the '
                        'noise'))
    if auth.get('b1_sim_cpu_ratio'):
        low, high = auth['b1_sim_cpu_ratio_ci95'] or (float('nan'), float('nan'))
        per_tick = ', '.join(f'{v:.3f}' for v in auth['b1_sim_cpu_ms_per_tick_with_key'])
        lines.append("auth: the simulator's CPU per tick (median ms of each mission) with the "
                     f'key {per_tick}, without '
                     + ', '.join(f'{v:.3f}' for v in auth['b1_sim_cpu_ms_per_tick_without_key'])
                     + f': ratio of the medians '
                     f'{auth["b1_sim_cpu_ratio"]:.3f} (95 % interval {low:.3f}-{high:.3f})')
    if auth['push_latency_ms_with_key'] and auth['push_latency_ms_without_key']:
        lines.append(f'auth: weight push latency median {auth["push_latency_ms_with_key"]:.1f}'
                     f' ms with the key, {auth["push_latency_ms_without_key"]:.1f} ms without')
    for name in ('weights', 'action', 'transition'):
        lines.append(f'auth: {name} ({tagging[name + "_bytes"]} B): serialize '
                     f'{tagging[name + "_serialize_ms"]:.3f} ms, serialize + tag '
                     f'{tagging[name + "_sign_ms"]:.3f} ms, check '
                     f'{tagging[name + "_check_ms"]:.3f} ms')
    lines.append(f'auth: one push (tag {auth["tagging"]["push_ms"]:.3f} ms of work: N agents\' '
                 'tags + one check)')
    if 'action_bytes_sign_ms' in tagging:
        lines.append(f'auth: an agent\'s tagged action: {tagging["action_bytes_sign_ms"]:.4f} ms '
                     f'written from numpy, {tagging["action_message_sign_ms"]:.4f} ms as an '
                     f'rclpy message; its tag {tagging["action_tag_ms"]:.4f} ms, one-shot HMAC '
                     f'{tagging["action_one_shot_tag_ms"]:.4f} ms'
                     + (f', a copy of an hmac.HMAC {tagging["action_hmac_copy_tag_ms"]:.4f} ms'
                        if 'action_hmac_copy_tag_ms' in tagging else ''))
    if 'action_tag_cold_ms' in tagging:
        lines.append(f'auth: with the caches flushed before each call: the tag '
                     f'{tagging["action_tag_cold_ms"]:.4f} ms, a copy of an hmac.HMAC '
                     f'{tagging["action_hmac_copy_tag_cold_ms"]:.4f} ms')
    return lines


def report_auth(args, auth):
    """Print and write the authentication part alone (``--only auth``)."""
    return report_part(args, 'auth', auth, auth_targets(auth), auth_lines(auth))


def report_part(args, name, result, targets, lines):
    """Print one part's lines and target verdicts; write ``{name: result, targets}``."""
    for item in targets.values():
        lines.append(f'target {item["target"]}: {item["value"]:,.3f} -> '
                     f'{"met" if item["met"] else "MISSED"}')
    print('\n'.join(lines))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({name: result, 'targets': targets}, indent=2) + '\n')
    return 0


def table(result):
    """Return the printed summary of the whole run."""
    lines = [f'{"B":>4} {"S":>5} {"ticks/s":>8} {"steady":>7} {"env-steps/s":>12} {"p50 ms":>7} '
             f'{"p99 ms":>7} {"in-process env-steps/s":>23} {"graph/in-proc":>13} '
             f'{"startup s":>9}']
    for key in result['ticks_per_s']:
        graph, inproc = result['env_steps_per_s'][key], result['inprocess_env_steps_per_s'][key]
        startup, steady = result['startup_s'][key], result['steady_ticks_per_s'][key]
        lines.append(f'{key:>4} {result["steps"][key]:>5} {result["ticks_per_s"][key]:>8,.0f} '
                     + (f'{steady:>7,.0f} ' if steady is not None else f'{"?":>7} ')
                     + f'{graph:>12,.0f} {result["tick_ms_p50"][key]:>7.2f} '
                     f'{result["tick_ms_p99"][key]:>7.2f} {inproc:>23,.0f} '
                     f'{graph / inproc:>12.2f}x '
                     + (f'{startup:>9.1f}' if startup is not None else f'{"?":>9}'))
    push = result['weight_push']
    if push['count']:
        lines.append(f'weight push (publish -> first action flown, {push["count"]} versions): '
                     f'median {result["weight_push_ms"]:.1f} ms, p90 {push["p90_ms"]:.1f} ms, '
                     f'max {push["max_ms"]:.1f} ms')
    training = result['training']
    settings = training['settings']
    lines.append(f'online training B={settings["num_worlds"]} S={settings["mission_steps"]} '
                 f'({settings["env_steps"]} env steps): graph '
                 + (f'{training["graph_wall_s"]:.1f} s' if training['graph_wall_s'] else '?')
                 + f' (ticks {training["graph_ticks_s"]:.1f} s, launcher '
                 f'{training["graph_total_s"]:.1f} s, {training["graph_updates"]} updates) vs '
                 f'in-process {training["inprocess_wall_s"]:.1f} s (process '
                 f'{training["inprocess_total_s"]:.1f} s, {training["inprocess_updates"]} '
                 'updates): ratio '
                 + (f'{training["ratio"]:.2f}x' if training['ratio'] else '?'))
    lines += auth_lines(result['auth'])
    lines += startup_lines(result['startup'])
    if 'baseline' in result:
        lines += baseline_lines(result['baseline'])
    for item in result['targets'].values():
        verdict = {True: 'met', False: 'MISSED', None: 'not measured'}[item['met']]
        value = item['value']
        lines.append(f'target {item["target"]}: '
                     + (f'{value:,.2f}' if value is not None else '-') + f' -> {verdict}')
    return '\n'.join(lines)


def main(argv=None):
    """Measure, print a table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=list(SIZES),
                        help='B values of the execute runs')
    parser.add_argument('--checkpoint', type=Path, default=Path('models/ctde_default.pt'))
    parser.add_argument('--quick', action='store_true', help='shorter runs (a smoke test)')
    parser.add_argument('--train-worlds', type=int, default=64,
                        help='B of the online-training comparison')
    parser.add_argument('--run-root', type=Path,
                        help='keep every run folder and log here (default: a temporary '
                             'folder, removed at the end)')
    parser.add_argument('--auth-pairs', type=int, default=3,
                        help='B = 1 missions with and without the key, alternated')
    parser.add_argument('--viz-pairs', type=int, default=3,
                        help='B = 1 missions with and without a markers subscriber, alternated')
    parser.add_argument('--startup-pairs', type=int, default=3,
                        help="default missions with forked and exec'ed nodes, alternated")
    parser.add_argument('--baseline', metavar='REF',
                        help='part 8: also measure against this commit (e.g. HEAD~3), built '
                             'in a worktree beside this checkout (with --only startup: its '
                             'run_swarm.sh beside this one)')
    parser.add_argument('--baseline-pairs', type=int, default=2,
                        help='runs of each tree in the baseline comparison, alternated')
    parser.add_argument('--threads-pairs', type=int, default=3,
                        help='compiled-world missions on its default threads and on one')
    parser.add_argument('--threads-size', type=int, default=256,
                        help='B of the --only threads missions')
    parser.add_argument('--sched-pairs', type=int, default=3,
                        help='missions with the nodes under SCHED_BATCH and under the '
                             'default policy, alternated, per --sched-sizes B')
    parser.add_argument('--sched-sizes', type=int, nargs='+', default=[1, 64, 256],
                        help='B values of the --only sched missions')
    parser.add_argument('--train-config', type=Path, action='append', default=[],
                        help='--only training: a parameter file both trainings read '
                             '(repeatable, e.g. ctde_release.yaml)')
    parser.add_argument('--train-env-steps', type=int, default=TRAIN_ENV_STEPS,
                        help='--only training: the env-step budget of each training')
    parser.add_argument('--training-pairs', type=int, default=2,
                        help='--only training: trainings each way, alternated')
    parser.add_argument('--only', choices=('graph', 'auth', 'viz', 'startup', 'baseline',
                                           'threads', 'sched', 'training'),
                        help='run one part alone')
    parser.add_argument('--json', type=Path)
    args = parser.parse_args(argv)
    if not args.checkpoint.is_file():
        parser.error(f'--checkpoint {args.checkpoint}: no such file')
    root = args.run_root or Path(tempfile.mkdtemp(prefix='bench_swarm-'))
    root = root.resolve()
    try:
        return measure(args, root)
    except BenchError as error:
        print(f'bench_swarm: error: {error}', file=sys.stderr)
        return 1
    finally:
        if args.run_root is None:
            shutil.rmtree(root, ignore_errors=True)


def measure(args, root):
    """Run every measurement (progress on stdout); print the table; write the JSON."""
    threads = torch.get_num_threads()
    actors, trained_world = load_actors(args.checkpoint)
    policy = GreedyActorPolicy(actors)
    world_config = load_world_config(overrides=trained_world)
    result = {name: {} for name in ('ticks_per_s', 'env_steps_per_s', 'tick_ms_p50',
                                    'tick_ms_p99', 'inprocess_env_steps_per_s', 'steps',
                                    'wall_s', 'startup_s', 'launcher_s', 'fallbacks',
                                    'steady_ticks_per_s', 'tick_phases_ms')}
    # The missions fly the shipped swarm section: say which node scheduling they ran under.
    result['swarm_scheduling'] = SwarmConfig().scheduling
    print(f'bench_swarm: runs in {root}', flush=True)
    if args.only == 'viz':
        return report_viz(args, viz_cost(root, args.checkpoint, world_config, args.viz_pairs,
                                         args.quick))
    if args.only == 'startup':
        baseline = Baseline(args.baseline, root) if args.baseline else None
        try:
            return report_startup(args, startup_cost(root, args.startup_pairs, baseline))
        finally:
            if baseline is not None:
                baseline.remove()
    if args.only == 'baseline':
        if not args.baseline:
            raise BenchError('--only baseline needs --baseline REF')
        return report_baseline(args, baseline_cost(root, args.checkpoint, args.baseline,
                                                   args.baseline_pairs, args.quick))
    if args.only == 'threads':
        return report_threads(args, threads_cost(root, args.checkpoint, args.threads_size,
                                                 args.threads_pairs, args.quick))
    if args.only == 'sched':
        return report_sched(args, sched_cost(root, args.checkpoint, args.sched_sizes,
                                             args.sched_pairs, args.quick, args.train_worlds))
    if args.only == 'training':
        return report_training(args, training_cost(root, args.train_config, args.train_worlds,
                                                   args.train_env_steps, args.training_pairs))
    if args.only == 'auth':
        return report_auth(args, auth_cost(root, args.checkpoint, actors, world_config,
                                           args.auth_pairs, args.quick))
    for size in args.sizes:
        steps = steps_for(size, args.quick)
        graph = graph_mission(root, args.checkpoint, size, steps)
        inproc = inprocess_world(policy, world_config, size, steps)
        key = str(size)
        for name in ('ticks_per_s', 'env_steps_per_s', 'tick_ms_p50', 'tick_ms_p99', 'wall_s',
                     'startup_s', 'launcher_s', 'fallbacks', 'steady_ticks_per_s',
                     'tick_phases_ms'):
            result[name][key] = graph[name]
        result['inprocess_env_steps_per_s'][key] = inproc
        result['steps'][key] = steps
        print(f'graph B={size} S={steps}: {graph["ticks_per_s"]:,.0f} ticks/s, '
              f'{graph["env_steps_per_s"]:,.0f} env-steps/s, p50 {graph["tick_ms_p50"]:.2f} ms,'
              f' p99 {graph["tick_ms_p99"]:.2f} ms ({graph["wall_s"]:.1f} s of ticks, steady '
              + (f'{graph["steady_ticks_per_s"]:,.0f}' if graph['steady_ticks_per_s'] else '?')
              + f' ticks/s after the first window, '
              f'launcher {graph["launcher_s"]:.1f} s, {graph["fallbacks"]} fallbacks); '
              f'in-process {inproc:,.0f} env-steps/s', flush=True)
        print("  where its simulator's tick went (median ms, wall / CPU): "
              + format_summary(graph['tick_phases_ms']), flush=True)

    if args.only == 'graph':  # parts 1 and 2 alone: the graph's tick targets
        return report_graph(args, result)
    latencies, push_settings = weight_push(root, args.quick)
    push = {'count': len(latencies), 'settings': push_settings, 'all_ms': latencies}
    if latencies:
        push.update(median_ms=statistics.median(latencies),
                    p90_ms=float(np.percentile(latencies, 90)), max_ms=max(latencies))
        print(f'weight push: {len(latencies)} versions, median {push["median_ms"]:.1f} ms, '
              f'p90 {push["p90_ms"]:.1f} ms, max {push["max_ms"]:.1f} ms', flush=True)
    else:
        print('weight push: no version >= 2 was flown', flush=True)
    result['weight_push_ms'] = push.get('median_ms')
    result['weight_push'] = push

    size = args.train_worlds
    steps, settings = training_budget(size, args.quick)
    graph = graph_training(root, size, steps, settings)
    print(f'online training through the graph, B={size} S={steps}: '
          + (f'{graph["wall_s"]:.1f} s' if graph['wall_s'] else '? s')
          + f' connected -> last update ({graph["ticks_s"]:.1f} s of ticks, '
          f'{graph["total_s"]:.1f} s launcher, {graph["updates"]} updates)', flush=True)
    inproc = inprocess_training(root, size, steps, settings)
    print(f'in-process training (uav_train), same budget: {inproc["wall_s"]:.1f} s loop '
          f'({inproc["total_s"]:.1f} s process, {inproc["updates"]} updates)', flush=True)
    result['training'] = {
        'graph_wall_s': graph['wall_s'], 'graph_ticks_s': graph['ticks_s'],
        'graph_total_s': graph['total_s'], 'graph_updates': graph['updates'],
        'inprocess_wall_s': inproc['wall_s'], 'inprocess_total_s': inproc['total_s'],
        'inprocess_updates': inproc['updates'],
        'ratio': graph['wall_s'] / inproc['wall_s'] if graph['wall_s'] else None,
        'settings': {'num_worlds': size, 'mission_steps': steps, 'env_steps': size * steps,
                     **settings, 'inprocess': {'training.eval_every': 10 * size * steps,
                                               'training.eval_episodes': 1}},
    }
    result['auth'] = auth_cost(root, args.checkpoint, actors, world_config, args.auth_pairs,
                               args.quick)
    result['startup'] = startup_cost(root, args.startup_pairs)
    if args.baseline:
        result['baseline'] = baseline_cost(root, args.checkpoint, args.baseline,
                                           args.baseline_pairs, args.quick)
    result['targets'] = check_targets(result)
    result['settings'] = {'quick': args.quick, 'checkpoint': str(args.checkpoint),
                          'training_torch_threads': threads}
    print(table(result))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
