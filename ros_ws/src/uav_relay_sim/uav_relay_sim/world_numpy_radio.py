"""
The numpy backend's radio and reward terms: association, interference, rates, credit.

``NumpyRadio`` works on the geometry of the last observation (``world_numpy``'s gains and
jamming, kept on the backend) with batch-last arrays, ``(N_U, N_C, B)`` and so on.
"""

import numpy as np
from uav_relay_sim import channel
from uav_relay_sim.world_step import Radio


class NumpyRadio:
    """The radio and reward terms of ``world_numpy.NumpyBackend``."""

    def __init__(self, constants, num_worlds):
        """Keep the sizes of B worlds of ``constants`` (a WorldConstants)."""
        c = self.config = constants.config
        self.constants = constants
        self.num_worlds = num_worlds
        self.num_uavs, self.num_pairs = c.num_uavs, c.num_pairs
        self.num_power_levels = len(constants.power_levels)
        self._uav_index = np.arange(c.num_uavs)[:, None, None]

    def radio(self, alive, any_alive, copies=1):
        """
        Associate pairs with UAVs and compute every hop's rate (batch-last arrays).

        :param alive: ``(N_U, copies * B)``: who may relay, per column.
        :param copies: how many copies of the batch's geometry lie side by side in the
            columns (``marginal_throughput``'s counterfactuals); 1 for the world itself.
        """
        c, n_pairs, n = self.config, self.num_pairs, self.num_uavs
        gain, tx_power = self._gain[:n, :2 * n_pairs], self._tx_power
        jam_uav, jam_dst = self._jam_uav, self._jam_dst
        if copies > 1:
            gain, tx_power = np.tile(gain, (1, 1, copies)), np.tile(tx_power, (1, copies))
            jam_uav, jam_dst = np.tile(jam_uav, (1, copies)), np.tile(jam_dst, (1, copies))
        g_su, g_ud = gain[:, :n_pairs], gain[:, n_pairs:]  # (N_U, N_C, columns)
        # Uplink and downlink side by side, (2, N_U, N_C, B): one call per rate step for both.
        signal = np.empty((2,) + g_su.shape)
        ul_signal, dl_signal = signal
        np.multiply(c.user_tx_power_w, g_su, out=ul_signal)
        np.multiply(tx_power[:, None, :], g_ud, out=dl_signal)
        assignment = self._associate(ul_signal, dl_signal, alive, any_alive)  # (N_C, B)
        relays = assignment == self._uav_index  # (N_U, N_C, B) one-hot, none if unserved
        load = relays.sum(axis=1)  # (N_U, B)
        relaying = load > 0
        interference = np.empty_like(signal)
        # Uplink: the sources of pairs relayed by other UAVs are co-channel interferers at
        # the UAV; its own pairs' sources are on their own sub-bands (FDMA), so not.
        own_group = (ul_signal * relays).sum(axis=1, keepdims=True)
        np.subtract(ul_signal.sum(axis=1, keepdims=True), own_group, out=interference[0])
        interference[0] += jam_uav[:, None, :]
        # Downlink: every other relaying UAV is a co-channel interferer at D_n (a UAV that
        # relays nothing is silent: its signal times False is 0).
        heard = dl_signal * relaying[:, None, :]
        np.subtract(heard.sum(axis=0, keepdims=True), dl_signal * relays, out=interference[1])
        interference[1] += jam_dst
        share = c.bandwidth_hz / np.maximum(load, 1)[:, None, :]
        rate = channel.shannon_rate(
            share, channel.sinr(signal, np.maximum(interference, 0.0), c.noise_power_w))
        uplink, downlink = (rate * relays).sum(axis=1)  # (N_C, B) each; 0 where unserved
        pair_rate = channel.two_hop_rate(uplink, downlink)
        return {'uplink': uplink, 'downlink': downlink, 'pair_rate': pair_rate,
                'throughput_mbps': pair_rate.sum(axis=0) / 1e6,
                'uav_throughput_mbps': (pair_rate * relays).sum(axis=1) / 1e6,
                'assignment': assignment, 'pairs_per_uav': load, 'relaying': relaying}

    @staticmethod
    def batch_first(radio):
        """Return ``radio``'s (batch-last) arrays as a batch-first Radio."""
        return Radio(radio['uplink'].T, radio['downlink'].T, radio['pair_rate'].T,
                     radio['throughput_mbps'], radio['uav_throughput_mbps'].T,
                     radio['assignment'].T, radio['pairs_per_uav'].T)

    def associate(self, alive, any_alive):
        """Return the pair -> UAV association at the current positions and powers, (N_C, B)."""
        n_pairs, n = self.num_pairs, self.num_uavs
        gain = self._gain[:n, :2 * n_pairs]
        ul_signal = self.config.user_tx_power_w * gain[:, :n_pairs]
        dl_signal = self._tx_power[:, None, :] * gain[:, n_pairs:]
        return self._associate(ul_signal, dl_signal, alive, any_alive)

    def _associate(self, ul_signal, dl_signal, alive, any_alive):
        """Each pair's UAV of the best bottleneck signal (-1: unserved), ``(N_C, columns)``."""
        score = np.where(alive[:, None, :], np.minimum(ul_signal, dl_signal), -np.inf)
        if self.config.max_pairs_per_uav >= self.num_pairs:
            return np.where(any_alive, score.argmax(axis=0), -1)
        return self._assign_with_capacity(score)

    def _assign_with_capacity(self, score):
        """Pairs in index order each take their best UAV that still has capacity."""
        cols = np.arange(score.shape[-1])
        assignment = np.full((self.num_pairs, len(cols)), -1)
        load = np.zeros((self.num_uavs, len(cols)), dtype=np.int64)
        for n in range(self.num_pairs):
            open_score = np.where(load < self.config.max_pairs_per_uav, score[:, n], -np.inf)
            best = open_score.argmax(axis=0)
            ok = np.isfinite(open_score[best, cols])
            assignment[n] = np.where(ok, best, -1)
            load[best[ok], cols[ok]] += 1
        return assignment

    def safety_and_cooperation(self, radio):
        """
        Return the terms of the UAV-UAV geometry after the move.

        :return: ``(collision (B,) bool, P_col (B,), R_coop (B,))``.
        """
        c = self.config
        pair_dist = np.sqrt(self._d2.reshape(-1)[self._pair_flat])  # (pairs, B)
        collision = (pair_dist < c.collision_distance_m).any(axis=0)
        risk = (c.risk_distance_m - pair_dist) / (c.risk_distance_m - c.collision_distance_m)
        np.maximum(risk, 0.0, out=risk)  # clip to [0, 1] (np.clip costs more calls)
        np.minimum(risk, 1.0, out=risk)
        collision_penalty = risk.sum(axis=0)
        if self.num_uavs > 1:
            nearest = np.sqrt(self._d2_uu.min(axis=1))
            spacing = np.tanh(nearest / c.ideal_spacing_m).sum(axis=0) / self.num_uavs
        else:
            spacing = np.ones(self.num_worlds)
        balance = radio['relaying'].sum(axis=0) / min(self.num_uavs, self.num_pairs)
        return collision, collision_penalty, 0.5 * (balance + spacing)

    def reward_terms(self, alive, radio, cooperation, collision_penalty, flight_penalty):
        """
        Return the unweighted reward terms (``reward_terms.GLOBAL_TERMS``, ``INDIVIDUAL_TERMS``).

        :return: ``(global terms (B, 4), individual terms (B, N, 3))``.
        """
        fair_share = self.constants.fair_share
        assign_bonus = np.minimum(radio['pairs_per_uav'], fair_share) / fair_share
        if self.config.credit == 'marginal':
            credit = self.marginal_throughput(alive, radio['throughput_mbps'])
        else:
            credit = radio['uav_throughput_mbps']
        global_terms = np.stack((radio['throughput_mbps'], cooperation, collision_penalty,
                                 flight_penalty), axis=-1)  # (B, 4)
        individual_terms = np.stack((credit.T, assign_bonus.T, np.broadcast_to(
            collision_penalty, (self.num_uavs, self.num_worlds)).T), axis=-1)  # (B, N, 3)
        return global_terms, individual_terms

    def marginal_throughput(self, alive, throughput):
        """
        Each UAV's marginal contribution: team throughput minus it without that UAV.

        The N counterfactual worlds ("UAV i silent") are one ``radio`` call over N copies
        of the batch side by side (column ``i * B + b``): every operation there works per
        column, so each column is computed exactly as a call of its own would.
        """
        n, b = self.num_uavs, self.num_worlds
        without = np.repeat(alive[:, None, :], n, axis=1)  # (N_U, copy i, B)
        without[np.arange(n), np.arange(n)] = False
        without = without.reshape(n, n * b)
        rest = self.radio(without, without.any(axis=0), copies=n)['throughput_mbps']
        return throughput - rest.reshape(n, b)
