#!/usr/bin/env python3
"""
Benchmark the learner: stacked actors vs N separate networks, replay, training speed.

    python scripts/bench_learner.py --json runs/bench_learner.json

Measured side by side in one run (interleaved, best of --repeats): actor updates per
second (forward, backward and Adam step at batch 320) of the stacked actors and of N
separate ``nn.Sequential`` networks with the same sizes, and their ratio; full CTDE learner
updates per second and training-loop env steps per second, each for the defaults and for
the released configuration (``config/ctde_release.yaml``: pairs o_i, smaller MLPs; the
training loop also with the previous release's extended o_i);
prioritized replay sample + priority update at batch 320 from a full 200k buffer.
"""

import argparse
import json
from pathlib import Path
import sys
import tempfile
import time

import numpy as np
import torch
from uav_agent.q_network import layer_sizes, StackedQNetwork
from uav_common.registry import resolve_sections
from uav_trainer.learner import CTDELearner
from uav_trainer.replay import PrioritizedReplay
from uav_trainer.training import Trainer

REPO = Path(__file__).resolve().parent.parent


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


def main(argv=None):
    """Measure, print, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--hidden', type=int, nargs='+', default=[128, 256])
    parser.add_argument('--count', type=int, default=100, help='updates per measurement')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--json', type=Path)
    args = parser.parse_args(argv)
    sections = resolve_sections([], [])
    world, learner_config = sections['world'], sections['learner']
    batch = learner_config.batch_size
    result = {'threads': torch.get_num_threads(), 'batch': batch, 'agents': world.num_uavs,
              'actor_updates_per_s': {}}
    print(f'torch threads: {torch.get_num_threads()}, batch {batch}, {world.num_uavs} agents')
    for width in args.hidden:
        stacked, separate = actor_benchmarks(world.num_uavs, world.obs_dim, world.num_actions,
                                             (width, width), batch, args.count, args.repeats)
        result['actor_updates_per_s'][str(width)] = {
            'stacked': stacked, 'separate': separate, 'ratio': stacked / separate}
        print(f'actors hidden {width}x{width}: stacked {stacked:,.0f} updates/s, '
              f'{world.num_uavs} separate {separate:,.0f} updates/s, '
              f'ratio {stacked / separate:.2f}x')

    # The full CTDE update: the defaults (paper o_i, 128/256 MLPs) against the released
    # configuration (pairs o_i, 64/128 MLPs), interleaved so both see the same machine.
    release = resolve_sections([REPO / 'ros_ws/src/uav_trainer/config/ctde_release.yaml'], [])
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

    release_file = [REPO / 'ros_ws/src/uav_trainer/config/ctde_release.yaml']
    # The previous release, the extended o_i (91 numbers), beside the released pairs o_i.
    for name, files, sets in (('default', [], []), ('release', release_file, []),
                              ('release_extended', release_file, ['world.obs_mode=extended'])):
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
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
