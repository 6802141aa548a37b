"""
Fly a policy for whole episodes over batched worlds and report the SPEC metrics.

Episode e of an evaluation is world ``e`` of seed ``seed`` (``RelayWorld.reset(seed,
world_ids)``), so every policy evaluated with the same seed meets the same starting
positions and the same ground-user trajectories (users do not react to UAVs).
"""

import numpy as np
from uav_common.policy_interface import PolicyView
from uav_relay_sim.episode_metrics import EpisodeAccumulator, summarize
from uav_relay_sim.viz_markers import dominance_radius_m
from uav_relay_sim.world import RelayWorld


def evaluate(policy, world_config, episodes, seed, num_worlds=32, progress=None,
             observer=None):
    """
    Fly ``episodes`` episodes with ``policy``; return per-episode records and the summary.

    :param policy: callable ``PolicyView -> (B, N) int actions``.
    :param world_config: the WorldConfig.
    :param episodes: number of episodes E (>= 1).
    :param seed: evaluation seed; episode e is world e of this seed.
    :param num_worlds: episodes flown side by side in one batch.
    :param progress: optional callable ``(episodes_done)`` called after each batch.
    :param observer: optional object with ``reset(ids, reset)`` and ``step(ids, step)``,
        called with each batch's episode ids at its start and after every step (a world
        goes on stepping after its episode ended, until the whole batch has).
    :return: ``(records, summary)``: a list of per-episode metric dicts (in episode order,
        each with ``episode``) and ``{metric: {'mean', 'ci95'}}``.
    """
    if episodes < 1:
        raise ValueError(f'episodes must be >= 1, got {episodes}')
    records = []
    for start in range(0, episodes, num_worlds):
        ids = np.arange(start, min(start + num_worlds, episodes))
        world = RelayWorld(world_config, len(ids))
        current = world.reset(seed, world_ids=ids)
        if observer is not None:
            observer.reset(ids, current)
        observations, mask = current.observations, current.action_mask
        accumulator = EpisodeAccumulator(len(ids))
        finished = {}
        while len(finished) < len(ids):
            actions = policy(PolicyView(observations, mask, world.snapshot(), world))
            step = world.step(np.asarray(actions))
            if observer is not None:
                observer.step(ids, step)
            for record in accumulator.add(step):
                finished.setdefault(record.pop('world'), record)
            observations, mask = step.observations, step.action_mask
        for index, episode in enumerate(ids):
            records.append({'episode': int(episode), **finished[index]})
        if progress is not None:
            progress(len(records))
    return records, summarize(records)


class MissionTrace:
    """
    An ``evaluate`` observer that keeps one episode as ``mission.npz`` holds a mission.

    After the evaluation, ``arrays()`` returns the keys the simulator writes (world 0 of a
    mission there, episode ``episode`` here): positions, transmit power, relay links, pair
    rates and throughput per step, the jammers and the area, so that
    ``uav_bringup.mission_plots`` draws either the same way.
    """

    def __init__(self, world_config, episode=0):
        """Trace episode ``episode`` of the evaluation in a world of ``world_config``."""
        self.config, self.episode = world_config, episode
        self.rows, self.done = [], False

    def reset(self, ids, reset):
        """Note where the traced episode is in this batch (if it is)."""
        hits = np.flatnonzero(ids == self.episode)
        self.index = int(hits[0]) if len(hits) else None

    def step(self, ids, step):
        """Keep the traced episode's step, until it ends."""
        if self.index is None or self.done:
            return
        b, c, n = self.index, self.config, self.config.num_uavs
        state = step.state[b]
        users = state[5 * n:].reshape(-1, 3)
        levels = np.asarray(c.power_levels_w)
        alive = step.info['energy_j'][b] > 0
        self.rows.append({
            'uav_positions': state[:3 * n].reshape(n, 3),
            'source_positions': users[:c.num_pairs],
            'destination_positions': users[c.num_pairs:],
            'uav_tx_power': np.where(alive, levels[step.info['applied_actions'][b]
                                                   % len(levels)], 0.0),
            'assignment': step.info['assignment'][b],
            'pair_rate_mbps': step.info['pair_rate_bps'][b] / 1e6,
            'throughput_mbps': step.info['throughput_mbps'][b:b + 1],
        })
        self.done = bool(step.terminated[b] or step.truncated[b])

    def arrays(self):
        """Return the traced episode as the arrays of ``mission.npz``."""
        if not self.rows:
            raise ValueError(f'episode {self.episode} was not flown')
        arrays = {key: np.stack([row[key] for row in self.rows]) for key in self.rows[0]}
        ends = np.zeros(len(self.rows), dtype=bool)
        ends[-1] = self.done
        return {**arrays, 'episode_ends': ends,
                'jammer_positions': np.asarray(self.config.jammer_positions_m).reshape(-1, 3),
                'area_size_m': self.config.area_size_m,
                'step_duration_s': self.config.step_duration_s,
                'power_levels_w': np.asarray(self.config.power_levels_w),
                'jammer_radius_m': dominance_radius_m(self.config)}
