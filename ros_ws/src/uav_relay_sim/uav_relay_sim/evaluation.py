"""
Fly a policy for whole episodes over batched worlds and report the SPEC metrics.

Episode e of an evaluation is world ``e`` of seed ``seed`` (``RelayWorld.reset(seed,
world_ids)``), so every policy evaluated with the same seed meets the same starting
positions and the same ground-user trajectories (users do not react to UAVs).
"""

import numpy as np
from uav_common.policy_interface import PolicyView
from uav_relay_sim.episode_metrics import EpisodeAccumulator, summarize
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
