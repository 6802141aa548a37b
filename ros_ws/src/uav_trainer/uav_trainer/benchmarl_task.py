"""
The relay world as a BenchMARL task, and the callback that logs its greedy evaluations.

Imported only by ``uav_trainer.peers`` when a BenchMARL algorithm trains (BenchMARL and
its hydra configs take seconds to import). A task is one scenario's world: BenchMARL
builds one vectorized ``RelayTorchEnv`` of ``num_envs`` worlds per collector from it.
"""

import csv
from pathlib import Path
import time

from benchmarl.environments.common import TaskClass
from benchmarl.experiment.callback import Callback
import numpy as np
from torchrl.data import Composite
from uav_relay_sim.torchrl_env import GROUP, RelayTorchEnv


class RelayTask(TaskClass):
    """BenchMARL's view of the relay world (discrete actions, a state, an action mask)."""

    def __init__(self, name, world_config, reward='global', obs_norm=None, state_norm=None):
        """
        Describe one world.

        :param name: the scenario's name (BenchMARL's task name, upper case).
        :param world_config: its WorldConfig.
        :param reward: ``RelayTorchEnv``'s ``reward``; ``obs_norm`` and ``state_norm`` its
            normalizations of o_i and of s.
        """
        super().__init__(name.upper(), {'reward': reward})
        self.world_config, self.reward, self.obs_norm = world_config, reward, obs_norm
        self.state_norm = state_norm

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        """Return a function building ``num_envs`` worlds as one TorchRL env."""
        world, reward, norm, state = (self.world_config, self.reward, self.obs_norm,
                                      self.state_norm)
        return lambda: RelayTorchEnv(num_worlds=num_envs, world_config=world,
                                     seed=seed or 0, reward=reward, device=device,
                                     obs_norm=norm, state_norm=state)

    def supports_continuous_actions(self):
        """Return False: 7 moves x 3 power levels."""
        return False

    def supports_discrete_actions(self):
        """Return True."""
        return True

    def has_render(self, env):
        """Return False (mission.gif is drawn by our own tools)."""
        return False

    def max_steps(self, env):
        """Return the episode length."""
        return self.world_config.episode_length

    def group_map(self, env):
        """Return ``{'uav': ['uav_0', ...]}``."""
        return env.group_map

    def observation_spec(self, env):
        """Return the group's o_i spec (unbatched)."""
        spec = env.full_observation_spec_unbatched
        return Composite({GROUP: Composite({'observation': spec[GROUP, 'observation'].clone()},
                                           shape=spec[GROUP].shape)})

    def action_mask_spec(self, env):
        """Return the group's safety-mask spec (unbatched)."""
        spec = env.full_observation_spec_unbatched
        return Composite({GROUP: Composite({'action_mask': spec[GROUP, 'action_mask'].clone()},
                                           shape=spec[GROUP].shape)})

    def state_spec(self, env):
        """Return the global state's spec (for QMIX's mixer and MAPPO's critic)."""
        return Composite({'state': env.full_observation_spec_unbatched['state'].clone()})

    def info_spec(self, env):
        """Return None (the diagnostics are root keys, logged by ``log_info``)."""
        return None

    def action_spec(self, env):
        """Return the group's action spec (unbatched)."""
        return env.full_action_spec_unbatched

    @staticmethod
    def env_name():
        """Return the environment's name."""
        return 'uav_relay'

    @staticmethod
    def log_info(batch):
        """Log the collected batch's mean throughput."""
        return {'collection/throughput_mbps':
                batch.get(('next', 'throughput_mbps')).mean().item()}


class Progress(Callback):
    """Write the collected and the greedy throughput to metrics.csv; report progress."""

    COLUMNS = ('env_steps', 'wall_s', 'team/throughput_mbps', 'eval/throughput_mbps',
               'eval/episode_reward')
    """metrics.csv's columns: those of ``uav_train``'s own metrics.csv that a peer has."""

    def __init__(self, path, total, progress=None):
        """
        Start metrics.csv: a row per collection (``team/*``) and per evaluation (``eval/*``).

        :param progress: callable ``(env_steps, total, status)`` after every collection.
        """
        super().__init__()
        self.path, self.total, self.progress = Path(path).resolve(), total, progress
        self.started = time.monotonic()
        with open(self.path, 'w', newline='') as f:
            csv.writer(f).writerow(self.COLUMNS)

    def __getstate__(self):
        """Pickle without the progress function or the experiment (into config.pkl)."""
        return {**{key: value for key, value in self.__dict__.items() if key != 'experiment'},
                'progress': None}

    def resume(self, path, frames, total, progress=None):
        """
        Go on from a checkpoint at ``frames`` env steps: drop the rows logged after it.

        The wall clock goes on from the last row kept.
        """
        self.path, self.total, self.progress = Path(path).resolve(), total, progress
        with open(self.path, newline='') as f:
            rows = list(csv.reader(f))
        kept = [rows[0]] + [row for row in rows[1:] if int(row[0]) <= frames]
        with open(self.path, 'w', newline='') as f:
            csv.writer(f).writerows(kept)
        before = float(kept[-1][1]) if len(kept) > 1 else 0.0
        self.started = time.monotonic() - before

    def elapsed(self):
        """Return the run's wall time in seconds (over every resumption)."""
        return time.monotonic() - self.started

    def frames(self):
        """Return the env steps collected so far."""
        return int(self.experiment.total_frames)

    def write(self, **values):
        """Append one row: env steps, wall time and ``values`` (the other columns nan)."""
        row = {'env_steps': self.frames(), 'wall_s': f'{time.monotonic() - self.started:.3f}',
               **values}
        with open(self.path, 'a', newline='') as f:
            csv.writer(f).writerow([row.get(name, 'nan') for name in self.COLUMNS])

    def on_batch_collected(self, batch):
        """Log and report the collection's throughput (the exploring policy's)."""
        throughput = batch.get(('next', 'throughput_mbps')).mean().item()
        self.write(**{'team/throughput_mbps': throughput})
        if self.progress is not None:
            self.progress(self.frames(), self.total,
                          f'collected throughput {throughput:.3f} Mbit/s')

    def on_evaluation_end(self, rollouts):
        """Log the evaluation's greedy throughput and episode reward."""
        throughput = np.mean([r.get(('next', 'throughput_mbps')).mean().item()
                              for r in rollouts])
        reward = np.mean([r.get(('next', 'global_reward')).sum(-2).mean().item()
                          for r in rollouts])
        self.write(**{'eval/throughput_mbps': throughput, 'eval/episode_reward': reward})
