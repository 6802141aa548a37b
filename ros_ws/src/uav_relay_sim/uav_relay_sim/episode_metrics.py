"""
The evaluation metrics of SPEC section 4, accumulated per episode over batched worlds.

Per episode: ``throughput_mbps`` (mean over steps of sum_n R_n, Mbit/s), ``collision_rate``
(fraction of steps with any UAV pair closer than the collision distance),
``collision_penalty`` (mean P_col per step), ``jammer_distance_m`` (mean over steps and UAVs
of the distance to the nearest jammer, m), ``global_reward`` (mean R_t per step) and
``individual_reward`` (mean over steps and UAVs of r_i). Over episodes: mean and the
half-width of a 95 % normal confidence interval.
"""

import math

import numpy as np

METRIC_KEYS = ('throughput_mbps', 'collision_rate', 'collision_penalty', 'jammer_distance_m',
               'global_reward', 'individual_reward')


class EpisodeAccumulator:
    """Sums per-step metrics of B worlds and emits one record per finished episode."""

    def __init__(self, num_worlds):
        """Start empty for ``num_worlds`` worlds."""
        self.num_worlds = num_worlds
        self._sums = {k: np.zeros(num_worlds) for k in METRIC_KEYS}
        self._steps = np.zeros(num_worlds)

    def add(self, step):
        """
        Add one world step (a ``uav_relay_sim.world.Step``).

        :return: records (dicts of METRIC_KEYS) of the episodes that this step ended, with
            ``world`` (the batch index) added.
        """
        info = step.info
        values = {
            'throughput_mbps': info['throughput_mbps'],
            'collision_rate': info['collision'].astype(float),
            'collision_penalty': info['collision_penalty'],
            'jammer_distance_m': info['jammer_distance_m'].mean(axis=1),
            'global_reward': step.global_reward,
            'individual_reward': step.individual_rewards.mean(axis=1),
        }
        for key, value in values.items():
            self._sums[key] += value
        self._steps += 1
        done = np.flatnonzero(step.terminated | step.truncated)
        records = []
        for world in done:
            record = {k: float(self._sums[k][world] / self._steps[world]) for k in METRIC_KEYS}
            record['world'] = int(world)
            records.append(record)
            for key in METRIC_KEYS:
                self._sums[key][world] = 0.0
            self._steps[world] = 0
        return records

    def state_dict(self):
        """Return the running sums (for checkpoints)."""
        return {'sums': {k: v.copy() for k, v in self._sums.items()},
                'steps': self._steps.copy()}

    def load_state_dict(self, state):
        """Restore what ``state_dict`` returned."""
        self._sums = {k: np.array(state['sums'][k], dtype=float) for k in METRIC_KEYS}
        self._steps = np.array(state['steps'], dtype=float)


def summarize(records):
    """
    Return ``{key: {'mean': m, 'ci95': h}}`` over episode records (h is None for one).

    :param records: episode records from ``EpisodeAccumulator.add``.
    """
    summary = {}
    for key in METRIC_KEYS:
        values = np.array([r[key] for r in records], dtype=float)
        mean = float(values.mean()) if values.size else math.nan
        ci95 = (float(1.96 * values.std(ddof=1) / math.sqrt(values.size))
                if values.size > 1 else None)
        summary[key] = {'mean': mean, 'ci95': ci95}
    return summary
