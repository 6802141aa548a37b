"""
The field's algorithms on our world: BenchMARL's MAPPO, IPPO, QMIX, VDN and IQL.

    uav_train --algorithm mappo --scenario paper --set training.seed=0 --run-dir runs/mappo

Each runs through BenchMARL's own experiment loop and its shipped algorithm config, on a
BenchMARL task (``RelayTask``) whose environment is the world's TorchRL face
(``uav_relay_sim.torchrl_env``): the same world, scenario and seed as ``ctde`` trains on,
and the same env-step budget (``training.total_env_steps``). What differs from BenchMARL's
shipped configs, and why (``CHANGES``):

* the discount is ``learner.gamma`` (the paper's 0.95, BenchMARL's 0.99): the same task;
* the networks are our actor's and critic's (``learner.actor_hidden``, ``critic_hidden``,
  ReLU) instead of BenchMARL's 256-256 tanh MLP: the comparison is of algorithms at equal
  capacity, and every peer's actor is exactly the MLP our agent nodes fly, so its policy is
  exported to ``policy.pt`` and flies in ``uav_evaluate`` and through the graph;
* observations are normalized by fixed statistics of a random-policy rollout of the world
  (seed ``NORM_SEED``, used by nothing else), with the clip our actors apply: our own
  learner normalizes online, and BenchMARL has no normalization of its own for a new task;
  the statistics go into the exported actors (``obs_norm``); the global state s (the input
  of QMIX's mixer and MAPPO's critic) likewise, from the same rollout;
* loggers: csv only (no wandb), no rendering; a checkpoint every tenth of the budget (the
  last two kept) and at the end, so that an interrupted run resumes (``resume_peer``,
  ``uav_train --resume RUN``) from its last whole checkpoint.

Every team member gets the global reward R_t (``task.reward=individual``: each its own
r_i); the reward weights are the world's, fixed (no curriculum). ``--peer-set
KEY=VALUE`` changes one BenchMARL value (``experiment.lr=1e-4``, ``algorithm.entropy_coef=
0.01``, ``task.reward=individual``); an unknown key is an error naming it.

The run folder gets ``config.yaml`` (our sections), ``benchmarl.json`` (every BenchMARL
value used), BenchMARL's own folder (its csv logs and checkpoint), ``metrics.csv`` (the
collected throughput and BenchMARL's greedy evaluations against env steps, in ``uav_train``'s
columns), ``policy.pt`` and ``summary.json`` (the greedy policy on the training-time
evaluation episodes, as ``uav_train``).
"""

import copy
import dataclasses
import json
import math
from pathlib import Path
import zipfile

import numpy as np
import torch
from uav_common.params import config_to_params, ConfigError
from uav_relay_sim.episode_metrics import METRIC_KEYS
from uav_relay_sim.evaluation import evaluate
from uav_relay_sim.torchrl_env import GROUP, RelayTorchEnv, REWARDS
from uav_relay_sim.world import RelayWorld
from uav_trainer.policy_file import GreedyActorPolicy, save_policy
from uav_trainer.q_network import StackedQNetwork

ALGORITHMS = ('mappo', 'ippo', 'qmix', 'vdn', 'iql')
NORM_SEED = 987_654
CHECKPOINTS_KEPT = 2
"""BenchMARL checkpoints a run keeps: one is whole even when a run dies while writing."""
"""Seed of the random-policy rollout whose statistics normalize the peers' observations."""
CHANGES = {
    'experiment.gamma': 'learner.gamma (the paper: 0.95), the task every method solves',
    'model': 'learner.actor_hidden with ReLU: our actor, at equal capacity',
    'critic_model': 'learner.critic_hidden with ReLU: our critic width',
    'experiment.max_n_frames': 'training.total_env_steps, the budget of every method',
    'experiment.loggers': 'csv only (no wandb account or network needed)',
    'experiment.render': 'false (no display)',
    'experiment.checkpoint_at_end': 'true (the policy is exported from it)',
    'experiment.checkpoint_interval': 'a tenth of the budget in whole collections, the last '
                                      f'{CHECKPOINTS_KEPT} kept: an interrupted run resumes',
    'task.observation': 'normalized by fixed random-rollout statistics, clipped as ours',
    'task.state': 'normalized likewise: the input of the mixers and centralized critics (raw, '
                  'its battery entries in J reach 2e4)',
}
"""What differs from BenchMARL's shipped experiment, algorithm and model configs, and why."""


def rollout_statistics(world_config, worlds=64, seed=NORM_SEED):
    """Return the mean and variance of o_i ``(obs_dim,)`` and of s ``(state_dim,)``."""
    world = RelayWorld(world_config, worlds)
    current = world.reset(seed)
    rng = np.random.default_rng(seed)
    seen, states = [], []
    for _ in range(world_config.episode_length):
        seen.append(current.observations.reshape(-1, world_config.obs_dim))
        states.append(np.asarray(current.state).reshape(-1, world_config.state_dim))
        allowed = np.where(current.action_mask, rng.random(current.action_mask.shape), -1.0)
        current = world.step(allowed.argmax(-1))

    def moments(rows):
        rows = np.concatenate(rows).astype(np.float64)
        return rows.mean(0), np.maximum(rows.var(0), 1e-6)
    return moments(seen), moments(states)


def observation_statistics(world_config, worlds=64, seed=NORM_SEED):
    """Return the mean and variance ``(obs_dim,)`` of o_i over a random-policy episode."""
    return rollout_statistics(world_config, worlds, seed)[0]


def mlp_config(hidden):
    """Return BenchMARL's MLP config with our layer widths and ReLU."""
    from benchmarl.models.mlp import MlpConfig
    return MlpConfig(num_cells=list(hidden), layer_class=torch.nn.Linear,
                     activation_class=torch.nn.ReLU, activation_kwargs=None,
                     norm_class=None, norm_kwargs=None)


def algorithm_config(name):
    """Return the shipped BenchMARL config of algorithm ``name``."""
    from benchmarl import algorithms
    classes = {'mappo': algorithms.MappoConfig, 'ippo': algorithms.IppoConfig,
               'qmix': algorithms.QmixConfig, 'vdn': algorithms.VdnConfig,
               'iql': algorithms.IqlConfig}
    if name not in classes:
        raise ConfigError(f'unknown algorithm {name!r} (known: ctde, {", ".join(ALGORITHMS)})')
    return classes[name].get_from_yaml()


def apply_peer_sets(experiment, algorithm, task, peer_sets):
    """Apply ``--peer-set`` values; ConfigError naming an unknown key or a bad value."""
    targets = {'experiment': experiment, 'algorithm': algorithm}
    for item in peer_sets:
        key, sep, text = item.partition('=')
        part, _, field = key.partition('.')
        if not sep or not field:
            raise ConfigError(f'--peer-set {item!r}: expected PART.KEY=VALUE')
        if part == 'task':
            if field != 'reward' or text not in REWARDS:
                raise ConfigError(f'--peer-set {item!r}: the task takes reward= one of '
                                  f'{", ".join(REWARDS)}')
            task['reward'] = text
            continue
        target = targets.get(part)
        if target is None or field not in {f.name for f in dataclasses.fields(target)}:
            known = sorted(f.name for f in dataclasses.fields(target)) if target else []
            raise ConfigError(f'--peer-set {item!r}: no BenchMARL key {key}'
                              + (f' (known: {", ".join(known)})' if known else
                                 ' (parts: experiment, algorithm, task)'))
        import yaml
        setattr(target, field, yaml.safe_load(text))


def experiment_config(sections, run_dir):
    """Return BenchMARL's shipped ExperimentConfig with our budget and bookkeeping."""
    from benchmarl.experiment import ExperimentConfig
    config = ExperimentConfig.get_from_yaml()
    config.gamma = sections['learner'].gamma
    config.max_n_frames = int(sections['training'].total_env_steps)
    config.loggers = ['csv']
    config.render = False
    config.checkpoint_at_end = True
    config.keep_checkpoints_num = CHECKPOINTS_KEPT
    config.save_folder = str(run_dir.resolve())
    config.sampling_device = config.train_device = config.buffer_device = 'cpu'
    return config


def checkpoint_interval(config, on_policy):
    """Return a tenth of ``config.max_n_frames``, rounded up to whole collections."""
    batch = (config.on_policy_collected_frames_per_batch if on_policy
             else config.off_policy_collected_frames_per_batch)
    return batch * max(1, math.ceil(0.1 * config.max_n_frames / batch))


def latest_checkpoint(run_dir):
    """
    Return the peer run's newest whole BenchMARL checkpoint, or None if it has none.

    A file cut short by a run that died while writing it is not a whole zip archive
    (torch's format) and is passed over for the one before it.
    """
    found = []
    for path in run_dir.glob('*/checkpoints/checkpoint_*.pt'):
        frames = path.stem.rpartition('_')[2]
        if frames.isdigit() and zipfile.is_zipfile(path):
            found.append((int(frames), path))
    return max(found)[1] if found else None


def export_actors(experiment, world_config, obs_norm, hidden):
    """
    Return BenchMARL's actor MLP and it as our StackedQNetwork (one copy per UAV if shared).

    The actor is BenchMARL's MLP over o_i (Q-values for QMIX, VDN, IQL; logits for MAPPO,
    IPPO): its greedy masked argmax is what our agents compute.
    """
    from torchrl.modules import MultiAgentMLP
    policy = experiment.group_policies[GROUP]
    mlps = [m for m in policy.modules() if isinstance(m, MultiAgentMLP)]
    if len(mlps) != 1:
        raise ValueError(f'expected one MultiAgentMLP in the {GROUP} policy, found '
                         f'{len(mlps)}')
    mlp = mlps[0]
    return mlp, stacked_actors(mlp, world_config, obs_norm, hidden)


def stacked_actors(mlp, world_config, obs_norm, hidden):
    """Return a MultiAgentMLP's parameters (and ``obs_norm``) as our StackedQNetwork."""
    n = world_config.num_uavs
    nets = [mlp.get_stateful_net()] if mlp.share_params else None
    if nets is None:
        params = mlp.params
        nets = []
        for agent in range(n):
            net = copy.deepcopy(mlp._empty_net)
            params[agent].to_module(net)
            nets.append(net)
    actors = StackedQNetwork(n, world_config.obs_dim, world_config.num_actions, hidden)
    state = actors.state_dict()
    for agent in range(n):
        linears = [m for m in nets[agent % len(nets)].modules()
                   if isinstance(m, torch.nn.Linear)]
        if len(linears) != len(hidden) + 1:
            raise ValueError(f'the actor has {len(linears)} layers, expected {len(hidden) + 1}')
        for k, layer in enumerate(linears):
            state[f'weights.{k}'][agent] = layer.weight.detach().T
            state[f'biases.{k}'][agent, 0] = layer.bias.detach()
    mean, var = obs_norm
    state['obs_norm.mean'][:] = torch.as_tensor(mean)
    state['obs_norm.var'][:] = torch.as_tensor(var)
    actors.load_state_dict(state)
    return actors


def export_difference(mlp, actors, world_config, obs_norm):
    """
    Return the largest |output difference| of BenchMARL's actor MLP and the exported actors.

    Both score the same observations of a fresh world (raw for ours, which normalize them
    first; normalized for BenchMARL's, as its env gives them): a wrong export shows here.
    """
    env = RelayTorchEnv(num_worlds=8, world_config=world_config, seed=NORM_SEED + 1,
                        obs_norm=obs_norm)
    raw = RelayWorld(world_config, 8).reset(NORM_SEED + 1).observations
    with torch.no_grad():
        theirs = mlp(env.reset()[GROUP, 'observation']).numpy()
    ours = np.stack([actor.q_values(raw[:, i]) for i, actor in
                     enumerate(GreedyActorPolicy(actors).agents)], axis=1)
    return float(np.abs(theirs - ours).max())


def train_peer(name, sections, run_dir, progress=None, peer_sets=(), scenario=None):
    """
    Train BenchMARL's ``name`` on the run's world; write the run folder; return the summary.

    :raises ConfigError: for an unknown algorithm or ``--peer-set`` key (before any output).
    """
    from benchmarl.experiment import Experiment
    world, training = sections['world'], sections['training']
    algorithm = algorithm_config(name)
    config = experiment_config(sections, run_dir)
    task_values = {'reward': 'global'}
    apply_peer_sets(config, algorithm, task_values, peer_sets)
    if not any(item.startswith('experiment.checkpoint_interval=') for item in peer_sets):
        config.checkpoint_interval = checkpoint_interval(config, algorithm.on_policy())
    obs_norm, state_norm = rollout_statistics(world)
    from uav_trainer.benchmarl_task import Progress, RelayTask
    task = RelayTask(scenario or 'paper', world, task_values['reward'], obs_norm, state_norm)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / 'benchmarl.json').write_text(json.dumps(
        {'algorithm': name, 'experiment': _plain(config), 'algorithm_config': _plain(algorithm),
         'model': {'num_cells': list(sections['learner'].actor_hidden), 'activation': 'ReLU'},
         'critic_model': {'num_cells': list(sections['learner'].critic_hidden),
                          'activation': 'ReLU'},
         'task': {'scenario': scenario or 'paper', **task_values}, 'changes': CHANGES,
         'world': config_to_params(world)}, indent=2, default=str) + '\n')
    callback = Progress(run_dir / 'metrics.csv', training.total_env_steps, progress)
    experiment = Experiment(task=task, algorithm_config=algorithm,
                            model_config=mlp_config(sections['learner'].actor_hidden),
                            critic_model_config=mlp_config(sections['learner'].critic_hidden),
                            seed=training.seed, config=config, callbacks=[callback])
    return _run_and_export(name, experiment, callback, sections, run_dir)


def resume_peer(sections, run_dir, checkpoint, progress=None):
    """
    Continue an interrupted peer run from a BenchMARL checkpoint; return the summary.

    BenchMARL rebuilds the experiment from the run's own ``config.pkl`` (algorithm, task,
    seed, every value) and the checkpoint (networks, optimizers, replay buffer, collector,
    env steps); ``sections['training'].total_env_steps`` may raise the budget. Rows of
    metrics.csv logged after the checkpoint are dropped (those steps run again) and its
    wall clock goes on from the checkpoint's.

    :raises ConfigError: if the checkpoint is not one of this run's or the run is done.
    """
    from benchmarl.experiment import Experiment
    from uav_trainer.benchmarl_task import Progress
    checkpoint = Path(checkpoint).resolve()
    if checkpoint.parents[1].parent != run_dir.resolve() or not zipfile.is_zipfile(checkpoint):
        raise ConfigError(f'{checkpoint} is not a whole BenchMARL checkpoint of {run_dir}')
    total = int(sections['training'].total_env_steps)
    frames = int(checkpoint.stem.rpartition('_')[2])
    if frames >= total:
        raise ConfigError(f'{run_dir} has run its {total} env steps: raise '
                          'training.total_env_steps to go on')
    experiment = Experiment.reload_from_file(
        str(checkpoint), experiment_patch={'save_folder': str(run_dir.resolve()),
                                           'max_n_frames': total})
    callbacks = [c for c in experiment.callbacks if isinstance(c, Progress)]
    if len(callbacks) != 1:
        raise ConfigError(f'{checkpoint}: the run has no metrics.csv callback')
    callbacks[0].resume(run_dir / 'metrics.csv', int(experiment.total_frames), total, progress)
    return _run_and_export(json.loads((run_dir / 'benchmarl.json').read_text())['algorithm'],
                           experiment, callbacks[0], sections, run_dir)


def _run_and_export(name, experiment, callback, sections, run_dir):
    """Run BenchMARL's loop; export the actors; fly them greedily; write summary.json."""
    world, training = sections['world'], sections['training']
    obs_norm = experiment.task.obs_norm
    experiment.run()
    wall = callback.elapsed()
    # BenchMARL rotates only the checkpoints its own process wrote: those from before a
    # resumption go here.
    written = sorted(run_dir.glob('*/checkpoints/checkpoint_*.pt'),
                     key=lambda path: int(path.stem.rpartition('_')[2]))
    for path in written[:-CHECKPOINTS_KEPT]:
        path.unlink()
    mlp, actors = export_actors(experiment, world, obs_norm, sections['learner'].actor_hidden)
    difference = export_difference(mlp, actors, world, obs_norm)
    if difference > 1e-3:
        raise ValueError(f"the exported actors differ from BenchMARL's by {difference:g}")
    save_policy(run_dir / 'policy.pt', actors, config_to_params(world),
                extra={'algorithm': name, 'trainer': 'benchmarl'})
    _, summary = evaluate(GreedyActorPolicy(actors), world, training.eval_episodes,
                          training.eval_seed, num_worlds=min(training.eval_episodes, 64))
    result = {'policy': name, 'algorithm': name, 'episodes': training.eval_episodes,
              'seed': training.eval_seed, 'env_steps': int(experiment.total_frames),
              'wall_s': wall, 'export_max_abs_difference': difference,
              **{k: summary[k] for k in METRIC_KEYS}}
    (run_dir / 'summary.json').write_text(json.dumps(result, indent=2) + '\n')
    return result


def _plain(config):
    """Return a dataclass config as plain values (classes by name)."""
    return {f.name: (getattr(config, f.name) if isinstance(
        getattr(config, f.name), (int, float, str, bool, list, dict, type(None)))
        else str(getattr(config, f.name))) for f in dataclasses.fields(config)}
