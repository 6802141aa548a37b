"""
A mission's log as the simulator keeps it: per-episode metrics and world 0's trajectory.

The simulator node adds each step here and writes the result at the end: ``summary.json``
(the episodes' metrics, as ``uav_evaluate --json`` has them, beside what the node adds)
and ``mission.npz`` (world 0's trajectories, power, relay links and pair rates per tick,
every world's throughput, the tick durations' source for the plots). Everything is
allocated, and its pages touched, for the whole mission at the start, so a long mission's
memory is known then and stays flat. Pure numpy: no rclpy.
"""

import json

import numpy as np
from uav_relay_sim.episode_metrics import EpisodeAccumulator, METRIC_KEYS, summarize
from uav_relay_sim.viz_markers import dominance_radius_m


def full(shape, value, dtype=np.float64):
    """Return an array of ``value`` whose pages are all touched (resident) now."""
    array = np.empty(shape, dtype)
    array.fill(value)
    return array


class MissionLog:
    """What ``summary.json`` and ``mission.npz`` are made of, for ``ticks`` ticks of B worlds."""

    def __init__(self, world_config, num_worlds, ticks):
        """Allocate for the whole mission (at most every world's episodes of ``ticks``)."""
        wc, b = world_config, num_worlds
        self.world_config = wc
        self.accumulator = EpisodeAccumulator(b)
        episodes = b * (ticks // wc.episode_length + 1)
        self.records = full((episodes, len(METRIC_KEYS)), np.nan)
        self.episodes = 0
        self.throughput = full((ticks, b), 0.0, np.float32)
        self.trajectory = {'uav_positions': full((ticks, wc.num_uavs, 3), 0.0, np.float32),
                           'source_positions': full((ticks, wc.num_pairs, 3), 0.0, np.float32),
                           'destination_positions': full((ticks, wc.num_pairs, 3), 0.0,
                                                         np.float32),
                           'uav_tx_power': full((ticks, wc.num_uavs), 0.0, np.float32)}
        # World 0's relay links (the UAV of each pair, -1 unserved) and pair rates, per tick.
        self.links = {'assignment': full((ticks, wc.num_pairs), -1, np.int16),
                      'pair_rate_mbps': full((ticks, wc.num_pairs), 0.0, np.float32)}
        self.tick_ms = full(ticks, 0.0)  # the node times its ticks into this
        self.episode_ends = full(ticks, False, bool)  # world 0: its episode ended there

    def add(self, row, step, snapshot, done):
        """
        Keep tick ``row``'s step: the episodes it ended, world 0's state and links.

        :param step: the world's Step; ``snapshot``: ``RelayWorld.snapshot()`` before any
            reset (where the episodes ended); ``done``: ``(B,)`` the worlds whose episode
            ended.
        """
        for record in self.accumulator.add(step):
            if self.episodes == len(self.records):  # episodes cut short (e.g. batteries)
                self.records = np.concatenate((self.records, np.full_like(self.records,
                                                                          np.nan)))
            self.records[self.episodes] = [record[k] for k in METRIC_KEYS]
            self.episodes += 1
        self.throughput[row] = step.info['throughput_mbps']
        for key, values in self.trajectory.items():
            values[row] = snapshot[key][0]
        self.links['assignment'][row] = step.info['assignment'][0]
        self.links['pair_rate_mbps'][row] = step.info['pair_rate_bps'][0] / 1e6
        self.episode_ends[row] = done[0]

    def metrics(self):
        """Return ``{metric: {'mean', 'ci95'}}`` over the finished episodes (METRIC_KEYS)."""
        records = [dict(zip(METRIC_KEYS, map(float, row)))
                   for row in self.records[:self.episodes]]
        summary = summarize(records)
        return {k: summary[k] for k in METRIC_KEYS}

    def tick_stats(self, ticks):
        """Return the p50, p99 and largest duration (ms) of the first ``ticks`` ticks."""
        tick_ms = self.tick_ms[:ticks]
        return {'tick_ms_p50': float(np.percentile(tick_ms, 50)),
                'tick_ms_p99': float(np.percentile(tick_ms, 99)),
                'tick_ms_max': float(np.max(tick_ms))}

    def write(self, run_dir, summary, ticks, jammers):
        """
        Write ``summary`` as ``summary.json`` (atomically) and ``mission.npz`` into ``run_dir``.

        :param ticks: the ticks flown (the arrays' rows kept).
        :param jammers: ``(J, 3)`` jammer positions, for the plots.
        """
        run_dir.mkdir(parents=True, exist_ok=True)
        tmp = run_dir / 'summary.json.tmp'
        tmp.write_text(json.dumps(summary, indent=2) + '\n')
        tmp.replace(run_dir / 'summary.json')
        wc = self.world_config
        np.savez_compressed(
            run_dir / 'mission.npz', throughput_mbps=self.throughput[:ticks],
            jammer_positions=jammers, area_size_m=wc.area_size_m,
            step_duration_s=wc.step_duration_s,
            power_levels_w=np.asarray(wc.power_levels_w),
            jammer_radius_m=dominance_radius_m(wc),
            episode_ends=self.episode_ends[:ticks],
            **{k: v[:ticks] for k, v in {**self.trajectory, **self.links}.items()})
