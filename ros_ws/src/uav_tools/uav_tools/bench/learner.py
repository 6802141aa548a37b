"""
Benchmark the learner: stacked actors vs N separate networks, replay, training speed.

    uav_bench learner --json runs/bench_learner.json

Measured side by side in one run (interleaved, best of --repeats): actor updates per
second (forward, backward and Adam step at batch 320) of the stacked actors and of N
separate ``nn.Sequential`` networks with the same sizes, and their ratio; full CTDE learner
updates per second and training-loop env steps per second, each for the defaults and for
the released configuration (``config/ctde_release.yaml``: pairs o_i, smaller MLPs; the
training loop also with the previous release's extended o_i);
prioritized replay sample + priority update at batch 320 from a full 200k buffer.

    uav_bench learner --baseline 773c7c7 --pairs 4 --steps 3200
        --json docs/runs/bench/learner/baseline.json

With ``--baseline REV`` it does only this: REV's training loop (a git worktree of REV, its
packages first on PYTHONPATH) alternated with this tree's (ABBA), each in its own process
on the released configuration of its own tree, seed 0, CPU, timed over ``--steps`` env
steps past ``learning_starts``; it prints each side's env-steps/s and updates/s and the
ratio this / REV with a 95 % interval over the pairs (``pair_statistics``), and the floor:
this tree's networks' forward + backward + Adam step on random batches in a tight loop
(``floor_rate``), with the ratio of the training loop's update rate to it.
"""

import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch
from uav_common.registry import resolve_sections
from uav_tools.harness import ab_order, machine, pair_statistics, REPO, write_json
from uav_trainer.learner import CTDELearner
from uav_trainer.q_network import layer_sizes, StackedQNetwork
from uav_trainer.replay import PrioritizedReplay
from uav_trainer.training import Trainer


def best_rate(function, count, repeats):
    """Return the best calls-per-second of ``function`` over ``repeats`` runs of ``count``."""
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(count):
            function()
        best = max(best, count / (time.perf_counter() - start))
    return best


def separate_mlp(obs_dim, actions, hidden):
    """One agent's MLP as a plain torch.nn stack (the unstacked reference)."""
    layers = []
    for index, (fan_in, fan_out) in enumerate(layer_sizes(obs_dim, hidden, actions)):
        if index:
            layers.append(torch.nn.ReLU())
        layers.append(torch.nn.Linear(fan_in, fan_out))
    return torch.nn.Sequential(*layers)


def actor_benchmarks(agents, obs_dim, actions, hidden, batch, count, repeats):
    """Return (stacked updates/s, separate updates/s)."""
    stacked = StackedQNetwork(agents, obs_dim, actions, hidden)
    stacked_opt = torch.optim.Adam(stacked.parameters(), lr=4e-4)
    separate = [separate_mlp(obs_dim, actions, hidden) for _ in range(agents)]
    separate_opt = [torch.optim.Adam(n.parameters(), lr=4e-4) for n in separate]
    obs = torch.randn(agents, batch, obs_dim)
    act = torch.randint(0, actions, (agents, batch, 1))
    target = torch.randn(agents, batch)

    def stacked_update():
        q = stacked(obs).gather(-1, act)[..., 0]
        loss = torch.nn.functional.huber_loss(q, target)
        stacked_opt.zero_grad()
        loss.backward()
        stacked_opt.step()

    def separate_update():
        for i, (network, optimizer) in enumerate(zip(separate, separate_opt)):
            q = network(obs[i]).gather(-1, act[i])[..., 0]
            loss = torch.nn.functional.huber_loss(q, target[i])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()

    rates = {'stacked': 0.0, 'separate': 0.0}
    for _ in range(repeats):  # interleaved, so both see the same machine state
        rates['stacked'] = max(rates['stacked'], best_rate(stacked_update, count, 1))
        rates['separate'] = max(rates['separate'], best_rate(separate_update, count, 1))
    return rates['stacked'], rates['separate']


def random_batch(rng, batch, n, o, s, a):
    """Return a learner batch of random transitions."""
    return {'state': rng.normal(size=(batch, s)).astype(np.float32),
            'observations': rng.normal(size=(batch, n, o)).astype(np.float32),
            'actions': rng.integers(0, a, (batch, n)),
            'global_reward': rng.normal(size=batch).astype(np.float32),
            'individual_rewards': rng.normal(size=(batch, n)).astype(np.float32),
            'next_state': rng.normal(size=(batch, s)).astype(np.float32),
            'next_observations': rng.normal(size=(batch, n, o)).astype(np.float32),
            'next_action_mask': np.ones((batch, n, a), dtype=bool),
            'terminated': np.zeros(batch, dtype=bool)}


def ctde_update(world, learner_config, batch):
    """Return a function that runs one full CTDE update of the learner of these configs."""
    learner = CTDELearner(learner_config, world.num_uavs, world.obs_dim, world.state_dim,
                          world.num_actions)
    data = random_batch(np.random.default_rng(0), batch, world.num_uavs, world.obs_dim,
                        world.state_dim, world.num_actions)
    weights = np.ones(batch)
    return lambda: learner.update(data, weights, env_steps=learner.updates * 16)


CHILD = """
import json, sys, tempfile, time
from pathlib import Path
from uav_common.registry import resolve_sections
from uav_trainer.training import Trainer
tree, steps = Path(sys.argv[1]), int(sys.argv[2])
files = [tree / 'ros_ws/src/uav_relay_sim/config/world.yaml',
         tree / 'ros_ws/src/uav_trainer/config/train.yaml',
         tree / 'ros_ws/src/uav_trainer/config/ctde_release.yaml']
sections = resolve_sections(files, ['training.device=cpu', 'training.seed=0'])
with tempfile.TemporaryDirectory() as tmp:
    trainer = Trainer(sections, Path(tmp))
    while trainer.env_steps < sections['training'].learning_starts + 16 * 16:
        trainer.iterate()  # past learning_starts, and the first updates warm
    import torch
    env, updates = trainer.env_steps, trainer.learner.updates
    cpu, wall = time.process_time(), time.perf_counter()
    while trainer.env_steps - env < steps:
        trainer.iterate()
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    out = {'env_steps': trainer.env_steps - env, 'updates': trainer.learner.updates - updates,
           'wall_s': wall, 'cpu_s': cpu, 'torch_threads': torch.get_num_threads(),
           'world_kernel': getattr(trainer.world, 'kernel', 'numpy')}
    if len(sys.argv) > 3 and sys.argv[3] == 'floor':
        from uav_tools.bench.learner import floor_rate
        out['floor_updates_per_s'] = floor_rate(trainer.learner, sections, seconds=6.0)
print('RESULT ' + json.dumps(out))
"""


def floor_rate(learner, sections, seconds):
    """
    Return the updates per second of the learner's networks on random batches, in a loop.

    What an update cannot do without: the critic on s and its target on s', the actors on o
    and (online and target) on o', the losses, one backward pass and both optimizers' steps,
    on tensors already made: no replay, no world, no bookkeeping.
    """
    wc, batch = sections['world'], sections['learner'].batch_size
    n, o, s, a = wc.num_uavs, wc.obs_dim, wc.state_dim, wc.num_actions
    generator = torch.Generator().manual_seed(0)
    state, next_state = torch.randn(batch, s, generator=generator), torch.randn(batch, s)
    obs, next_obs = torch.randn(n, batch, o, generator=generator), torch.randn(n, batch, o)
    actions = torch.randint(0, a, (n, batch, 1), generator=generator)
    reward = torch.randn(batch, generator=generator)

    def update():
        with torch.no_grad():
            y_v = reward + 0.95 * learner.target_critic(next_state)
            best = learner.actors(next_obs).argmax(dim=-1, keepdim=True)
            y_q = reward + 0.95 * learner.target_actors(next_obs).gather(-1, best)[..., 0]
        value = learner.critic(state)
        q = learner.actors(obs).gather(-1, actions)[..., 0]
        loss = (torch.nn.functional.huber_loss(value, y_v)
                + torch.nn.functional.huber_loss(q, y_q, reduction='none').mean(dim=1).sum())
        learner.critic_optimizer.zero_grad(set_to_none=True)
        learner.actor_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        learner.critic_optimizer.step()
        learner.actor_optimizer.step()

    for _ in range(20):
        update()
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        update()
        count += 1
    return count / (time.perf_counter() - start)


def python_path(tree):
    """Return PYTHONPATH that imports ``tree``'s packages (ros_ws/src/PKG/PKG) first."""
    own = [str(p.parent.parent) for p in sorted((tree / 'ros_ws' / 'src').glob('*/*/__init__.py'))
           if p.parent.name == p.parent.parent.name]
    return os.pathsep.join([*own, os.environ.get('PYTHONPATH', '')])


def run_child(tree, steps, floor, threads=None):
    """
    Run the training loop of ``tree`` for ``steps`` env steps; return its JSON.

    :param threads: torch's threads there, through ``OMP_NUM_THREADS`` (None: its own).
    """
    env = {**os.environ, 'PYTHONPATH': python_path(tree)}
    if threads is not None:
        env['OMP_NUM_THREADS'] = str(threads)
    command = [sys.executable, '-c', CHILD, str(tree), str(steps)]
    if floor:
        command.append('floor')
    done = subprocess.run(command, env=env, capture_output=True, text=True, cwd=tree)
    lines = [line for line in done.stdout.splitlines() if line.startswith('RESULT ')]
    if done.returncode != 0 or not lines:
        raise SystemExit(f'uav_bench learner: the run in {tree} failed: '
                         f'{(done.stderr or done.stdout).strip().splitlines()[-1:]}')
    return json.loads(lines[-1][len('RESULT '):])


def baseline_comparison(ref, pairs, steps, baseline_threads=None):
    """
    Alternate REF's training loop and this tree's (ABBA), same config and seed; compare.

    REF is checked out in a git worktree (removed afterwards); both run the released
    configuration of their own tree through ``Trainer.iterate`` for ``steps`` env steps past
    ``learning_starts`` (in their own process: each side's thread settings are its own,
    unless ``baseline_threads`` sets REF's).
    """
    commit = subprocess.run(['git', 'rev-parse', '--short', ref], cwd=REPO, text=True,
                            capture_output=True)
    if commit.returncode != 0:
        raise SystemExit(f'uav_bench learner: --baseline {ref}: {commit.stderr.strip()}')
    commit = commit.stdout.strip()
    runs = {'this': [], 'baseline': []}
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / 'baseline_tree'
        subprocess.run(['git', 'worktree', 'add', '--detach', '--force', str(tree), commit],
                       cwd=REPO, check=True, capture_output=True)
        try:
            for pair in range(pairs):
                for name in ab_order(pair, ('this', 'baseline')):
                    result = run_child(REPO if name == 'this' else tree, steps,
                                       floor=name == 'this',
                                       threads=None if name == 'this' else baseline_threads)
                    runs[name].append(result)
                    print(f'pair {pair + 1}/{pairs}: {name:8s} '
                          f"{result['env_steps'] / result['wall_s']:7.0f} env-steps/s "
                          f"{result['updates'] / result['wall_s']:6.1f} updates/s "
                          f"(threads {result['torch_threads']}, world "
                          f"{result['world_kernel']})", flush=True)
        finally:
            subprocess.run(['git', 'worktree', 'remove', '--force', str(tree)], cwd=REPO,
                           capture_output=True)
    rates = {name: {'env_steps_per_s': [r['env_steps'] / r['wall_s'] for r in rs],
                    'updates_per_s': [r['updates'] / r['wall_s'] for r in rs],
                    'env_steps_per_cpu_s': [r['env_steps'] / r['cpu_s'] for r in rs]}
             for name, rs in runs.items()}
    floors = [r['floor_updates_per_s'] for r in runs['this']]
    floor_ratio = pair_statistics(rates['this']['updates_per_s'], floors)
    return {'ref': ref, 'commit': commit, 'pairs': pairs, 'steps': steps, 'runs': runs,
            'rates': rates, 'baseline_threads': baseline_threads,
            'ratio_env_steps_per_cpu_s': pair_statistics(
                rates['this']['env_steps_per_cpu_s'], rates['baseline']['env_steps_per_cpu_s']),
            'ratio_env_steps': pair_statistics(rates['this']['env_steps_per_s'],
                                               rates['baseline']['env_steps_per_s']),
            'ratio_updates': pair_statistics(rates['this']['updates_per_s'],
                                             rates['baseline']['updates_per_s']),
            'floor_updates_per_s': floors, 'update_to_floor': floor_ratio}


def interval(stats):
    """Return '1.23x (95 % 1.10 .. 1.38)'."""
    if stats['low'] is None:
        return f"{stats['ratio']:.2f}x (one pair: no interval)"
    return f"{stats['ratio']:.2f}x (95 % {stats['low']:.2f} .. {stats['high']:.2f})"


def report_baseline(result):
    """Print the comparison."""
    for name in ('this', 'baseline'):
        rates = result['rates'][name]
        label = 'this' if name == 'this' else result['commit']
        print(f"{label}: env-steps/s {statistics.median(rates['env_steps_per_s']):,.0f}, "
              f"updates/s {statistics.median(rates['updates_per_s']):,.1f} (medians of "
              f"{result['pairs']})")
    print(f"this / {result['commit']}: env-steps/s {interval(result['ratio_env_steps'])}, "
          f"updates/s {interval(result['ratio_updates'])}; env steps per CPU second "
          f"{interval(result['ratio_env_steps_per_cpu_s'])}")
    print(f"floor (the networks' forward + backward + Adam on random batches): "
          f"{statistics.median(result['floor_updates_per_s']):,.0f} updates/s; the training "
          f"loop's update rate / floor {interval(result['update_to_floor'])}")


RELEASE_FILE = REPO / 'ros_ws/src/uav_trainer/config/ctde_release.yaml'


def parser():
    """Return the command line's parser."""
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument('--hidden', type=int, nargs='+', default=[128, 256])
    p.add_argument('--count', type=int, default=100, help='updates per measurement')
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--baseline', metavar='REV',
                   help="only compare the released configuration's training loop with REV's "
                        '(a git worktree of REV), alternated')
    p.add_argument('--pairs', type=int, default=4,
                   help='with --baseline: runs of each side, alternated (ABBA)')
    p.add_argument('--steps', type=int, default=8000,
                   help='with --baseline: env steps timed past learning_starts')
    p.add_argument('--baseline-threads', type=int,
                   help="with --baseline: REV's torch threads (OMP_NUM_THREADS; default: its "
                        'own choice)')
    p.add_argument('--json', type=Path)
    return p


def actor_part(args, sections, result):
    """Time the stacked actors against N separate networks at each ``--hidden`` width."""
    world, batch = sections['world'], sections['learner'].batch_size
    for width in args.hidden:
        stacked, separate = actor_benchmarks(world.num_uavs, world.obs_dim, world.num_actions,
                                             (width, width), batch, args.count, args.repeats)
        result['actor_updates_per_s'][str(width)] = {
            'stacked': stacked, 'separate': separate, 'ratio': stacked / separate}
        print(f'actors hidden {width}x{width}: stacked {stacked:,.0f} updates/s, '
              f'{world.num_uavs} separate {separate:,.0f} updates/s, '
              f'ratio {stacked / separate:.2f}x')


def ctde_part(args, sections, result):
    """
    Time the full CTDE update of the defaults against the released configuration's.

    The defaults (paper o_i, 128/256 MLPs) against the release (pairs o_i, 64/128 MLPs),
    interleaved so both see the same machine.
    """
    world, learner_config = sections['world'], sections['learner']
    batch = learner_config.batch_size
    release = resolve_sections([RELEASE_FILE], [])
    updates = {'default': ctde_update(world, learner_config, batch),
               'release': ctde_update(release['world'], release['learner'], batch)}
    rates = dict.fromkeys(updates, 0.0)
    for _ in range(args.repeats):
        for name, update in updates.items():
            rates[name] = max(rates[name], best_rate(update, args.count, 1))
    result['learner_updates_per_s'] = rates['default']
    result['learner_updates_per_s_release'] = rates['release']
    print(f'CTDE learner (critic + actors): defaults (hidden {learner_config.actor_hidden}/'
          f'{learner_config.critic_hidden}) {rates["default"]:,.0f} updates/s, release '
          f'(hidden {release["learner"].actor_hidden}/{release["learner"].critic_hidden}, '
          f'o_i of {release["world"].obs_dim}) {rates["release"]:,.0f} updates/s, '
          f'ratio {rates["release"] / rates["default"]:.2f}x')


def replay_part(args, sections, result):
    """Time a prioritized replay's sample and priority update from a full 200k buffer."""
    world, batch = sections['world'], sections['learner'].batch_size
    rng = np.random.default_rng(0)
    n, o, s, a = world.num_uavs, world.obs_dim, world.state_dim, world.num_actions
    data = random_batch(rng, batch, n, o, s, a)
    capacity = 200_000
    replay = PrioritizedReplay(capacity, {k: (v.shape[1:], v.dtype) for k, v in data.items()})
    for _ in range(0, capacity, 10_000):
        replay.add({k: np.repeat(v[:1], 10_000, axis=0) for k, v in data.items()})

    def sample_and_update():
        sample = replay.sample(batch, 0.5)
        replay.update_priorities(sample.indices, rng.random(batch))
    rate = best_rate(sample_and_update, args.count, args.repeats)
    result['replay_sample_update_us'] = 1e6 / rate
    print(f'prioritized replay (200k, batch {batch}): sample + priority update '
          f'{1e6 / rate:,.0f} us')


def loop_part(result):
    """Time the training loop: defaults, the release and the previous release's o_i."""
    # The previous release, the extended o_i (91 numbers), beside the released pairs o_i.
    for name, files, sets in (('default', [], []), ('release', [RELEASE_FILE], []),
                              ('release_extended', [RELEASE_FILE],
                               ['world.obs_mode=extended'])):
        with tempfile.TemporaryDirectory() as tmp:
            trainer = Trainer(resolve_sections(files, ['training.learning_starts=2000',
                                                       'training.total_env_steps=100000000',
                                                       *sets]),
                              Path(tmp))
            while trainer.env_steps < 2000:
                trainer.iterate()
            iterations = 100
            start = time.perf_counter()
            for _ in range(iterations):
                trainer.iterate()
            rate = iterations * trainer.config.num_worlds / (time.perf_counter() - start)
        key = 'training_env_steps_per_s' + ('' if name == 'default' else f'_{name}')
        result[key] = rate
        print(f'training loop, {name} config (B = {trainer.config.num_worlds}, '
              f'{trainer.config.update_to_data_ratio:g} updates per env step): '
              f'{rate:,.0f} env-steps/s; 1.2e6 steps in {1.2e6 / rate / 60:.1f} min')


def main(argv=None):
    """Measure, print, write the JSON."""
    args = parser().parse_args(argv)
    if args.baseline:
        result = baseline_comparison(args.baseline, args.pairs, args.steps,
                                     args.baseline_threads)
        result.update({'command': 'uav_bench learner ' + ' '.join(
            sys.argv[1:] if argv is None else argv), **machine()})
        report_baseline(result)
        write_json(args.json, result)
        return 0
    sections = resolve_sections([], [])
    world, batch = sections['world'], sections['learner'].batch_size
    result = {'threads': torch.get_num_threads(), 'batch': batch, 'agents': world.num_uavs,
              'actor_updates_per_s': {}}
    print(f'torch threads: {torch.get_num_threads()}, batch {batch}, {world.num_uavs} agents')
    actor_part(args, sections, result)
    ctde_part(args, sections, result)
    replay_part(args, sections, result)
    loop_part(result)
    write_json(args.json, result)
    return 0


if __name__ == '__main__':
    sys.exit(main())
