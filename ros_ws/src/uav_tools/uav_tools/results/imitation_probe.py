"""
Can an actor represent a heuristic from its o_i? Supervised imitation per observation mode.

    uav_results imitation --json docs/runs/probes/imitation_probe.json

Flies ``--teacher`` (safe_greedy) with ``--noise`` of its actions replaced by uniform ones
(so the states are not only the teacher's own), in worlds of the released configuration
that differ only in ``world.obs_mode``, stepped with the same actions (the observation does
not change the dynamics). For each mode it fits the actors' network (``StackedQNetwork``,
the released 64x64) to the teacher's actions by cross-entropy and reports the share of the
teacher's actions it reproduces on held-out steps. A diagnostic for the learner's inputs: a
policy the actor cannot even imitate is a policy Q-learning will not find either.

``--teacher planner`` imitates the centralized planner reference (global knowledge) from
the local o_i alone: how much of its coordination a decentralized actor can carry.
``--fly E`` then flies each imitated actor greedily on E episodes of ``--fly-seed`` (the
training-time evaluation seed by default: tuning episodes, not the held-out ones) beside the
teacher itself.
"""

import argparse
import dataclasses
import json
from pathlib import Path
import sys

import numpy as np
from uav_agent.baselines import make_baseline
from uav_agent.planner import PLANNER_NAME, PlannerPolicy
from uav_common.policy_interface import PolicyView
from uav_common.registry import resolve_sections
from uav_relay_sim.evaluation import evaluate
from uav_relay_sim.world import RelayWorld
from uav_trainer.policy_file import GreedyActorPolicy

CONFIGS = ['ros_ws/src/uav_relay_sim/config/world.yaml',
           'ros_ws/src/uav_trainer/config/train.yaml',
           'ros_ws/src/uav_trainer/config/ctde_release.yaml']


def collect(sections, modes, teacher, worlds, steps, noise, seed):
    """Return ``{mode: observations (T, N, O)}``, the teacher's actions and the masks."""
    base = sections['world']
    configs = {mode: dataclasses.replace(base, obs_mode=mode) for mode in modes}
    flown = {mode: RelayWorld(config, worlds, kernel='numpy')
             for mode, config in configs.items()}
    current = {mode: world.reset(seed) for mode, world in flown.items()}
    policy = make_teacher(teacher, base, sections['baselines'], seed)
    rng = np.random.default_rng(seed)
    observations = {mode: [] for mode in modes}
    labels = []
    lead = modes[0]
    for _ in range(steps):
        world = flown[lead]
        view = PolicyView(current[lead].observations, current[lead].action_mask,
                          world.snapshot(), world)
        label = np.asarray(policy(view))
        labels.append(label)
        for mode in modes:
            observations[mode].append(current[mode].observations.copy())
        random = rng.integers(0, base.num_actions, label.shape)
        actions = np.where(rng.random(label.shape) < noise, random, label)
        for mode, world in flown.items():
            step = world.step(actions)
            done = step.terminated | step.truncated
            current[mode] = world.reset_worlds(done) if done.any() else step
    return ({mode: np.concatenate(obs) for mode, obs in observations.items()},
            np.concatenate(labels))


def make_teacher(name, world_config, baseline_config, seed):
    """Return a heuristic or the planner reference by name."""
    if name == PLANNER_NAME:
        return PlannerPolicy(world_config, baseline_config)
    return make_baseline(name, world_config, baseline_config, seed)


def fit(observations, labels, hidden, iterations, batch, seed, held_out):
    """Fit the stacked actors by cross-entropy; return the held-out agreement and them."""
    import torch
    from uav_trainer.q_network import StackedQNetwork
    torch.manual_seed(seed)
    x = torch.as_tensor(observations)
    y = torch.as_tensor(labels)
    train = len(x) - held_out
    n, dim = x.shape[1], x.shape[2]
    actions = int(y.max()) + 1
    net = StackedQNetwork(n, dim, max(actions, 21), hidden,
                          generator=torch.Generator().manual_seed(seed))
    net.obs_norm.update(x[:train])
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(seed + 1)
    for _ in range(iterations):
        rows = torch.randint(0, train, (batch,), generator=generator)
        logits = net(x[rows].transpose(0, 1))  # (N, batch, A)
        loss = torch.nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]),
                                                 y[rows].t().reshape(-1))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        predicted = net(x[train:].transpose(0, 1)).argmax(-1)
    return float((predicted == y[train:].t()).float().mean()), net.eval()


def main(argv=None):
    """Collect, fit each mode, print and write the agreements."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--teacher', default='safe_greedy')
    parser.add_argument('--modes', nargs='+', default=['extended', 'pairs'])
    parser.add_argument('--worlds', type=int, default=64)
    parser.add_argument('--steps', type=int, default=600)
    parser.add_argument('--noise', type=float, default=0.3)
    parser.add_argument('--iterations', type=int, default=3000)
    parser.add_argument('--hidden', type=int, nargs='+', default=[64, 64])
    parser.add_argument('--seed', type=int, default=7)
    parser.add_argument('--threads', type=int, default=1)
    parser.add_argument('--fly', type=int, default=0, metavar='E',
                        help='fly each imitated actor (and the teacher) on E episodes')
    parser.add_argument('--fly-seed', type=int, default=None,
                        help='their seed (default: training.eval_seed)')
    parser.add_argument('--json', type=Path)
    args = parser.parse_args(argv)
    import torch
    torch.set_num_threads(args.threads)
    sections = resolve_sections(CONFIGS)
    observations, labels = collect(sections, args.modes, args.teacher, args.worlds,
                                   args.steps, args.noise, args.seed)
    held_out = max(len(labels) // 8, 1)
    results, flown = {}, {}
    fly_seed = sections['training'].eval_seed if args.fly_seed is None else args.fly_seed
    for mode in args.modes:
        results[mode], net = fit(observations[mode], labels, tuple(args.hidden),
                                 args.iterations, 320, args.seed, held_out)
        print(f'imitation_probe: {mode} (o_i of {observations[mode].shape[-1]} numbers): '
              f'{results[mode]:.3f} of {args.teacher} actions reproduced on '
              f'{held_out * labels.shape[1]} held-out decisions', flush=True)
        if args.fly:
            config = dataclasses.replace(sections['world'], obs_mode=mode)
            flown[mode] = fly(GreedyActorPolicy(net), config, args.fly, fly_seed)
    if args.fly:
        teacher = make_teacher(args.teacher, sections['world'], sections['baselines'],
                               fly_seed)
        flown[args.teacher] = fly(teacher, sections['world'], args.fly, fly_seed)
        for name, summary in flown.items():
            print(f'imitation_probe: flown {name}: throughput '
                  f'{summary["throughput_mbps"]["mean"]:.3f} ± '
                  f'{summary["throughput_mbps"]["ci95"]:.3f} Mbit/s, collision penalty '
                  f'{summary["collision_penalty"]["mean"]:.3f} ({args.fly} episodes of seed '
                  f'{fly_seed})', flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({**vars(args), 'json': str(args.json),
                                         'agreement': results, 'flown': flown},
                                        indent=2) + '\n')
    return 0


def fly(policy, world_config, episodes, seed):
    """Return the throughput and collision penalty of ``policy`` over the episodes."""
    _, summary = evaluate(policy, world_config, episodes, seed, num_worlds=min(episodes, 64))
    return {k: summary[k] for k in ('throughput_mbps', 'collision_penalty', 'collision_rate')}


if __name__ == '__main__':
    sys.exit(main())
