"""
The numpy backend of the relay world: the reference physics, as batched array arithmetic.

``NumpyBackend`` observes and steps a ``world_state.WorldState`` (batch-last arrays, so
numpy's inner loops run over the worlds: that layout is what makes one call over 256
worlds cost little more than one). It is the reference and the default; the compiled
backend (``world_backend.KernelBackend``) computes the same model. The radio (association,
interference, rates) and the reward terms are in ``world_numpy_radio``.
"""

import numpy as np
from uav_common.reward_terms import weighted_rewards
from uav_relay_sim import channel
from uav_relay_sim.counter_rng import uniform_at
from uav_relay_sim.safety import apply_mask
from uav_relay_sim.world_constants import packing
from uav_relay_sim.world_numpy_radio import NumpyRadio
from uav_relay_sim.world_step import Reset, step_result

WAYPOINT_STREAM = 1 << 32
"""counter_rng's stream of the waypoint draws (the compiled backend's too)."""


def nearest_indices(squared_distances, k, out=None):
    """
    Return the indices of the k smallest values along the last axis, smallest first.

    Sorting plain numbers is much faster than argsort, so each non-negative float64 is
    packed with its index in its lowest mantissa bits (their bit patterns sort like the
    values) and the packed keys are sorted. Values closer than 2^-46 relative (about 1e-14)
    are ordered by index, as a stable argsort orders exact ties.

    :param out: optional C-contiguous int64 scratch array of ``squared_distances``' shape
        for the packed keys (its content is overwritten).
    """
    low, high, index = packing(squared_distances.shape[-1])
    if out is None:
        out = np.empty(squared_distances.shape, dtype=np.int64)
    # Reading the floats' bits in place packs straight into ``out``, in its (C) order.
    packed = np.bitwise_and(np.asarray(squared_distances, dtype=np.float64).view(np.int64),
                            high, out=out)
    packed |= index
    packed.sort(axis=-1)
    return packed[..., :k] & low


class NumpyBackend(NumpyRadio):
    """The reference physics of B worlds in numpy (``world_backend.WorldBackend``)."""

    name = 'numpy'

    def __init__(self, constants, num_worlds):
        """Precompute the flat indices of B worlds of ``constants`` (a WorldConstants)."""
        super().__init__(constants, num_worlds)
        self._move_table = np.ascontiguousarray(constants.moves.T)  # (3, 7)
        # The jammers' positions in every world, (3, J, B): origins of links like the UAVs.
        self._jammer_origins = np.repeat(constants.jammers.T[:, :, None], num_worlds, axis=2)
        self._init_indices(num_worlds)

    def _init_indices(self, b):
        """
        Precompute the flat indices the observation and the step gather with.

        The geometry is one C-contiguous ``(3, O, M, B)`` array of offsets from each origin
        (the N_U UAVs, then the J jammers) to every node (the 2 N_C ground users, then the
        UAVs); flat indices into it and into its ``(O, M, B)`` squared distances and gains
        replace multi-array fancy indexing.
        """
        c = self.config
        n, users, levels = self.num_uavs, 2 * self.num_pairs, self.num_power_levels
        m, origins = users + n, n + len(self.constants.jammers)
        uav, world = np.arange(n), np.arange(b)
        # (i, node i of the UAVs, b): a UAV's distance to itself, set to infinity.
        self._self_flat = ((uav * m + users + uav)[:, None] * b + world).reshape(-1)
        upper_i, upper_j = np.triu_indices(n, 1)
        # (i, UAV j, b) for every UAV pair i < j, (pairs, B).
        self._pair_flat = (upper_i * m + users + upper_j)[:, None] * b + world
        # (component, UAV i, user 0, b) for the K nearest, (3, B, N, K); + user * B selects
        # a user. Component 0 is also the index into the (O, M, B) gains. Component first
        # and full size, so that adding the user offsets is one plain contiguous pass.
        base = (np.arange(3)[:, None] * origins + uav) * m * b  # (3, N)
        base = base[:, None, :, None] + world[None, :, None, None]
        self._rel_base = np.repeat(base, c.obs_num_users, axis=3)
        # The M nearest UAVs as nodes (users + j) of the same offsets, (3, B, N, M).
        self._uav_rel_base = np.repeat(base, c.obs_uavs, axis=3) + users * b
        self._packed_uav = np.empty((b, n, n), dtype=np.int64)
        # Action mask (B, N, A) from the move mask (7, N, B): action a is move a // P.
        bb, nn, aa = np.meshgrid(world, uav, np.arange(c.num_actions), indexing='ij')
        self._mask_index = ((aa // levels) * n + nn) * b + bb
        self._stay_allowed = np.ones((1, n, b), dtype=bool)
        # (b, i) -> b * N * A + i * A: where world b's UAV i's actions start in the mask.
        self._mask_base = np.arange(b * n).reshape(b, n) * c.num_actions
        self._packed = np.empty((b, n, users), dtype=np.int64)

    # ------------------------------------------------------------------ the protocol
    def first_outside(self, actions, count):
        """Whether any of the int64 ``actions`` lies outside ``[0, count)``."""
        # One pass for both bounds: a negative int64 read as uint64 is >= 2^63.
        return actions.view(np.uint64).max() >= count

    def jammer_distance(self):
        """Each UAV's distance to its nearest jammer ``(B, N_U)`` at the last observation."""
        if not len(self.constants.jammers):
            return np.full((self.num_worlds, self.num_uavs), np.inf)
        closest = self._jam_d2_uav[0]  # squared distances from the last observation
        for squared in self._jam_d2_uav[1:]:
            closest = np.minimum(closest, squared)
        return np.sqrt(closest).T  # the square root keeps the minimum

    def step(self, state, actions, mask, weights):
        """
        Step ``state`` (its step counters already advanced) under int64 ``actions``.

        :param mask: the action mask the actions meet (of the last observation).
        :param weights: the reward weights, a mapping of ``reward_terms.WEIGHT_NAMES``.
        :return: ``(Step, Reset)``: the step, and the observation at s_{t+1}.
        """
        # Who is alive at the start of the step, as the mask was computed.
        alive, any_alive = self._alive, self._any_alive
        safe, masked, flight_penalty = self._fly(state, actions, mask, alive)
        self._move_users(state)
        seen = self.observe(state)
        radio = self.radio(alive, any_alive)
        collision, collision_penalty, cooperation = self.safety_and_cooperation(radio)
        global_terms, individual_terms = self.reward_terms(
            alive, radio, cooperation, collision_penalty, flight_penalty)
        rewards = weighted_rewards(global_terms, individual_terms, weights)
        weighted = (weights['w_thr'] * radio['throughput_mbps'],
                    weights['w_coop'] * cooperation, -weights['w_col'] * collision_penalty,
                    -weights['w_fly'] * flight_penalty)
        done = (~self._any_alive,
                (state.step_count >= self.config.episode_length) & self._any_alive)
        terms = (collision, collision_penalty, flight_penalty, cooperation, global_terms,
                 individual_terms)
        motion = (self.jammer_distance(), state.energy.T.copy(), safe, masked)
        return step_result(seen, rewards, done, self.batch_first(radio), terms, motion,
                           weighted), seen

    def observe(self, state):
        """Compute the geometry, o_i, s and the mask at ``state``'s positions: a Reset."""
        c, layout = self.config, self.constants.layout
        b, n, users = self.num_worlds, self.num_uavs, 2 * self.num_pairs
        offsets, d2, gain = self._geometry(state)
        self._tx_power = state.tx_power  # what the radio transmits with
        alive = state.energy > 0
        self._alive, self._any_alive = alive, alive.any(axis=0)
        moves = self.constants.move_rule.allowed_moves(state.pos, alive, offsets[:, :n, users:],
                                                       self._d2_uu)
        moves = np.concatenate((self._stay_allowed, moves))  # Stay, at any power
        mask = moves.reshape(-1)[self._mask_index]
        obs = np.empty((b, n, layout.obs_dim), dtype=np.float32)
        obs[..., :layout.own] = state.uav.transpose(2, 1, 0)  # position, energy, tau_stay
        if c.obs_mode == 'pairs':
            self._pair_observation(obs, offsets, gain)
        else:
            self._user_observation(obs, offsets, d2, gain)
        s = np.empty((b, layout.state_dim), dtype=np.float32)
        s[:, :layout.energy_at].reshape(b, n, 3)[...] = state.pos.transpose(2, 1, 0)
        s[:, layout.energy_at:layout.users_at].reshape(b, 2, n)[...] = \
            state.uav[3:].transpose(2, 0, 1)
        s[:, layout.users_at:].reshape(b, users, 3)[...] = state.users.transpose(2, 1, 0)
        return Reset(obs, s, mask)

    # ------------------------------------------------------------------- observing
    def _geometry(self, state):
        """
        Return the offsets, squared distances and gains from every origin to every node.

        Offsets from each origin (the UAVs, then the jammers) to every node (the ground
        users, then the UAVs): (3, N + J, 2C + N, B). One pass gives the user links, the
        UAV-UAV geometry and the jamming links; the jamming at the destinations and UAVs
        is kept for the radio.
        """
        c = self.config
        n, p, users = self.num_uavs, self.num_pairs, 2 * self.num_pairs
        nodes = np.concatenate((state.users, state.pos), axis=1)
        origins = np.concatenate((state.pos, self._jammer_origins), axis=1)
        offsets = nodes[:, None, :, :] - origins[:, :, None, :]
        d2 = channel.squared_norm(offsets, axis=0)  # (N + J, 2C + N, B)
        d2.reshape(-1)[self._self_flat] = np.inf  # a UAV is not its own neighbour
        self._d2, self._d2_uu = d2, d2[:n, users:]
        self._jam_d2_uav = d2[n:, users:]  # (J, N, B) for jammer_distance
        gain = channel.gain_from_squared_distance(d2, c.path_loss_exponent,
                                                  c.min_link_distance_m)
        self._gain = gain
        # Jamming at the destinations and the UAVs (nodes C on), (C + N, B).
        jam = channel.received_jamming(gain[n:, p:], self.constants.jammer_power)
        self._jam_dst, self._jam_uav = jam[:p], jam[p:]
        return offsets, d2, gain

    def _user_observation(self, obs, offsets, d2, gain):
        """Fill the 'paper' and 'extended' o_i: the K users, then (extended) the rest."""
        c, layout = self.config, self.constants.layout
        b, n, k = self.num_worlds, self.num_uavs, c.obs_num_users
        # K nearest users per UAV, sorted by distance (a sort along a contiguous last
        # axis), then gathered by flat index straight into the (B, N, K, .) layout.
        order = nearest_indices(d2[:n, :2 * self.num_pairs].transpose(2, 0, 1), k,
                                out=self._packed)
        if c.obs_order == 'index':  # the same K users, listed S_1..S_C, D_1..D_C
            order.sort(axis=-1)
        at = order * b
        at = at[None] + self._rel_base  # (3, B, N, K)
        rel_k = offsets.reshape(-1)[at]
        gain_k = gain.reshape(-1)[at[0]]  # (B, N, K)
        per_user = layout.users_block(obs)
        per_user[..., :3] = rel_k.transpose(1, 2, 3, 0)
        per_user[..., 3] = channel.to_db(gain_k)
        if c.obs_mode == 'extended':
            self._extend_observation(obs, order, offsets)

    def _extend_observation(self, obs, order, offsets):
        """Fill the extended part of o_i: user roles, their partners, the M nearest UAVs."""
        b = self.num_worlds
        per_user = self.constants.layout.extended_block(obs)
        per_user[..., 0] = np.where(order < self.num_pairs, 1.0, -1.0)
        flat = offsets.reshape(-1)
        partner = self.constants.partner[order] * b + self._rel_base  # (3, B, N, K)
        per_user[..., 1:] = flat[partner].transpose(1, 2, 3, 0)
        self._nearest_uavs(obs, offsets)

    def _pair_observation(self, obs, offsets, gain):
        """
        Fill the 'pairs' o_i: every pair's PAIR_FEATURES, the nearest midpoint first.

        With ``obs_pair_order: index`` they stand in pair order instead.

        A UAV then finds the pair it would fly to in the first entry (Safe-Greedy's choice,
        which a 64x64 actor imitated to 73 % from this layout and 29 % from the extended
        o_i's pair-index layout, where it has to compute the distances and their argmin).
        """
        n, p = self.num_uavs, self.num_pairs
        rel = offsets[:, :n, :2 * p]  # (3, N, 2C, B): UAV -> every ground user
        src, dst = rel[:, :, :p], rel[:, :, p:]
        mid = 0.5 * (src + dst)
        horizontal = np.sqrt(mid[0] * mid[0] + mid[1] * mid[1])  # (N, C, B)
        db = channel.to_db(gain[:n, :2 * p])
        features = np.concatenate((mid, horizontal[None], src, dst, db[None, :, :p],
                                   db[None, :, p:]), axis=0)  # (F, N, C, B)
        if self.config.obs_pair_order == 'index':  # slot n is pair n
            order = np.broadcast_to(np.arange(p)[None, :, None], horizontal.shape)
        else:
            order = nearest_indices(horizontal.transpose(0, 2, 1), p).transpose(0, 2, 1)
            features = np.take_along_axis(features, order[None], axis=2)
        self.constants.layout.pairs_block(obs)[...] = features.transpose(3, 1, 2, 0)
        if self.config.obs_relayed:  # the association the radio makes at these positions
            assignment = self.associate(self._alive, self._any_alive)  # (C, B)
            mine = assignment[None] == np.arange(n)[:, None, None]  # (N, C, B)
            self.constants.layout.relayed_block(obs)[...] = np.take_along_axis(
                mine, order, axis=1).transpose(2, 0, 1)
        self._nearest_uavs(obs, offsets)

    def _nearest_uavs(self, obs, offsets):
        """Fill the last 3 M numbers of o_i: dx, dy, dz of the M nearest other UAVs."""
        b, m = self.num_worlds, self.config.obs_uavs
        if m:
            nearest = nearest_indices(self._d2_uu.transpose(2, 0, 1), m, out=self._packed_uav)
            at = nearest * b + self._uav_rel_base  # (3, B, N, M)
            self.constants.layout.uavs_block(obs)[...] = offsets.reshape(-1)[at].transpose(
                1, 2, 3, 0)

    # ---------------------------------------------------------------------- motion
    def _fly(self, state, actions, mask, alive):
        """
        Mask the actions, move the UAVs and pay their flight energy (motion and energy).

        :return: ``(applied actions (B, N), masked (B, N), P_fly (B,))``.
        """
        k, levels = self.constants, self.num_power_levels
        # The safety mask: a masked action becomes Stay at the chosen power level.
        safe, masked = apply_mask(actions, mask, levels, row_offsets=self._mask_base)
        move, level = np.divmod(safe, levels)
        # (N, B). The mask only lets a UAV with an empty battery stay, so no alive test here.
        move = move.T
        power = k.power_levels[level.T]
        pos, energy, tau_stay = state.pos, state.energy, state.tau_stay
        np.add(pos, self._move_table[:, move], out=pos)
        extra = k.extra_energy[move]
        flight_penalty = extra.sum(axis=0) / self.num_uavs / k.max_extra  # mean over UAVs
        # An empty battery stays empty: max(0 - cost, 0) = 0, as the cost is >= 0.
        np.subtract(energy, k.move_cost[move], out=energy)
        np.maximum(energy, 0.0, out=energy)
        tau_stay += 1.0
        tau_stay *= move == 0  # 0 after any move
        state.tx_power = np.where(alive, power, 0.0)
        return safe, masked, flight_penalty

    def _move_users(self, state):
        """Random waypoint: move toward the waypoint; draw a new one on arrival."""
        speed = self.config.user_speed_m_per_step
        if speed <= 0:
            return
        xy = state.users[:2]
        delta = state.waypoints - xy  # (2, 2C, B)
        squared = delta * delta
        dist = np.sqrt(squared[0] + squared[1])
        reached = dist <= speed
        delta *= np.where(reached, 1.0, speed / np.maximum(dist, 1e-12))
        xy += delta
        if reached.any():
            # Only the new waypoints are drawn: uniform(keys, counter, (2, 2C)) at the slots
            # of the users that arrived (x at slot user, y at slot 2C + user).
            user, world = np.divmod(np.flatnonzero(reached), self.num_worlds)
            slots = user + np.array([[0], [2 * self.num_pairs]])
            fresh = uniform_at(state.keys[world], WAYPOINT_STREAM + state.step_count[world],
                               slots)
            state.waypoints[:, user, world] = fresh * self.config.area_size_m
        if self.constants.convoy:
            state.follow_sources()
