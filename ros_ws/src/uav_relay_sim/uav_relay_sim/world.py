"""
The relay world under jamming as a batched numpy simulator: B independent worlds at once.

Every array has the worlds on its first axis (``(B, ...)``); B = 1 is a valid world. A step
applies the safety mask to the actions, moves the UAVs and the ground users, associates
each ground pair with a UAV relay, computes the two-hop rates through the channel model
(``uav_relay_sim.channel``) and the rewards of the paper. Randomness is counter-based
(``uav_relay_sim.counter_rng``): world b's episodes depend only on (seed, b), so stepping
B worlds together gives exactly the results of stepping each alone.

Choices the paper leaves open, all set in ``WorldConfig``:

* Association: each pair goes to the UAV with the best interference-free bottleneck signal
  ``min(P_user G(S_n, u), P_u G(u, D_n))``, pairs in index order, at most
  ``max_pairs_per_uav`` per UAV; a UAV shares W equally among its pairs (FDMA).
* Co-channel interference: the uplinks of all sources share one band and the downlinks of
  all relaying UAVs share another; each receiver hears every other transmitter of its band
  at full power (a conservative bound: sub-band splits are not modelled). A UAV relaying no
  pair does not transmit.
* Energy: each step costs hover power, plus move or climb power, times the step; a UAV whose
  battery is empty stays where it is, relays nothing and draws nothing. The episode
  terminates when every battery is empty and is truncated at ``episode_length``.
* tau_stay: the number of consecutive steps the UAV has stayed put (after the mask), 0 after
  any move.
* Rewards (``reward_*`` in the info): P_col = sum over UAV pairs of
  clip((d_risk - d) / (d_risk - d_col), 0, 1); P_fly = mean over UAVs of the extra (move or
  climb) energy of the step relative to the largest possible; R_coop = (fraction of UAVs
  relaying a pair, relative to min(N_U, N_C) + mean tanh(nearest-UAV distance / ideal
  spacing)) / 2; B_assign(i) = min(pairs of i, fair share) / fair share with fair share
  ceil(N_C / N_U).
"""

import math
from typing import NamedTuple

import numpy as np
from uav_relay_sim import channel
from uav_relay_sim.counter_rng import derive_keys, uniform
from uav_relay_sim.curriculum import WEIGHT_NAMES
from uav_relay_sim.safety import action_mask, apply_mask, move_mask, move_vectors

_INIT_STREAM = 0
_WAYPOINT_STREAM = 1 << 32


class Reset(NamedTuple):
    """What a policy needs to act, for every world."""

    observations: np.ndarray
    """``(B, N, obs_dim)`` float32 local observations o_i."""
    state: np.ndarray
    """``(B, state_dim)`` float32 global state s (for the centralized critic only)."""
    action_mask: np.ndarray
    """``(B, N, num_actions)`` bool, True where the safety mask allows the action."""


class Step(NamedTuple):
    """The outcome of one step of every world: s_{t+1} and the rewards of the transition."""

    observations: np.ndarray
    """``(B, N, obs_dim)`` float32 o_{t+1} (the final ones where an episode just ended)."""
    state: np.ndarray
    """``(B, state_dim)`` float32 s_{t+1}."""
    action_mask: np.ndarray
    """``(B, N, num_actions)`` bool mask at s_{t+1}."""
    global_reward: np.ndarray
    """``(B,)`` float64 R_t."""
    individual_rewards: np.ndarray
    """``(B, N)`` float64 r_{i,t}."""
    terminated: np.ndarray
    """``(B,)`` bool: every battery is empty (no bootstrapping)."""
    truncated: np.ndarray
    """``(B,)`` bool: the episode reached its length (bootstrapping is valid)."""
    info: dict
    """Per-world diagnostics; see ``RelayWorld.step``."""


def nearest_indices(squared_distances, k):
    """
    Return the indices of the k smallest values along the last axis, smallest first.

    Sorting plain numbers is much faster than argsort, so each non-negative float64 is
    packed with its index in its lowest mantissa bits (their bit patterns sort like the
    values) and the packed keys are sorted. Values closer than 2^-46 relative (about 1e-14)
    are ordered by index, as a stable argsort orders exact ties.
    """
    count = squared_distances.shape[-1]
    bits = max(1, (count - 1).bit_length())
    low = np.int64((1 << bits) - 1)
    packed = np.ascontiguousarray(squared_distances, dtype=np.float64).view(np.int64) & ~low
    packed |= np.arange(count, dtype=np.int64)
    packed.sort(axis=-1)
    return packed[..., :k] & low


class RelayWorld:
    """
    B independent worlds of N_U UAV relays, N_C ground pairs and J static jammers.

    The public API is batch-first (``(B, ...)``). Inside, arrays are batch-last
    (``(3, N, B)`` positions, ``(N, B)`` energies) so numpy's inner loops run over the
    worlds: that layout is what makes one call over 256 worlds cost little more than one.
    """

    def __init__(self, config, num_worlds=1):
        """
        Create the worlds; call ``reset`` before ``step``.

        :param config: a WorldConfig.
        :param num_worlds: B, the number of independent worlds stepped together.
        """
        if not isinstance(num_worlds, int) or isinstance(num_worlds, bool) or num_worlds < 1:
            raise ValueError(f'num_worlds must be an integer >= 1, got {num_worlds!r}')
        self.config = config
        self.num_worlds = num_worlds
        c = config
        self.num_uavs, self.num_pairs = c.num_uavs, c.num_pairs
        self.num_power_levels = len(c.power_levels_w)
        self.num_actions = c.num_actions
        self.obs_dim, self.state_dim = c.obs_dim, c.state_dim
        self.moves = move_vectors(c.move_step_m, c.climb_step_m)
        self.power_levels = np.asarray(c.power_levels_w, dtype=float)
        self.jammers = np.asarray(c.jammer_positions_m, dtype=float).reshape(-1, 3)
        self.reward_weights = {k: float(getattr(c, k)) for k in WEIGHT_NAMES}
        extra = np.array([0.0, 1, 1, 1, 1, 0, 0]) * c.move_power_w
        extra[5] = c.climb_power_w
        self._extra_energy = extra * c.step_duration_s
        self._hover_energy = c.hover_power_w * c.step_duration_s
        self._max_extra = max(float(extra.max()) * c.step_duration_s, 1e-12)
        self._fair_share = math.ceil(c.num_pairs / c.num_uavs)
        self._uav_index = np.arange(c.num_uavs)[:, None, None]
        self._upper = np.triu_indices(c.num_uavs, 1)
        self._diagonal = np.arange(c.num_uavs)
        # Flat index of (UAV i, user 0, world b) in an (N, 2C, B) array; + user * B selects.
        self._gather_base = (np.arange(c.num_uavs)[:, None, None] * (2 * c.num_pairs)
                             * num_worlds + np.arange(num_worlds)[None, :, None])
        self._seed = None

    # ------------------------------------------------------------------ reset
    def reset(self, seed, world_ids=None):
        """
        Start a new episode in every world.

        :param seed: integer seed of the run (>= 0).
        :param world_ids: the identity of each world ``(B,)``, default ``0 .. B-1``; world
            b of a batch equals a single world reset with ``world_ids=[b]``.
        :return: a Reset with the first observations, state and masks.
        """
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f'seed must be an integer >= 0, got {seed!r}')
        ids = np.arange(self.num_worlds) if world_ids is None else np.asarray(world_ids)
        if ids.shape != (self.num_worlds,) or not np.issubdtype(ids.dtype, np.integer):
            raise ValueError(f'world_ids must be {self.num_worlds} integers, got {world_ids!r}')
        if (ids < 0).any():
            raise ValueError('world_ids must be >= 0')
        self._seed = int(seed)
        self.world_ids = ids.astype(np.uint64)
        self.episode = np.zeros(self.num_worlds, dtype=np.uint64)
        self._keys = np.zeros(self.num_worlds, dtype=np.uint64)
        b, n, users = self.num_worlds, self.num_uavs, 2 * self.num_pairs
        self._pos = np.zeros((3, n, b))
        self._users = np.zeros((3, users, b))
        self._waypoints = np.zeros((2, users, b))
        self._energy = np.zeros((n, b))
        self._tau_stay = np.zeros((n, b))
        self._tx_power = np.zeros((n, b))
        self.step_count = np.zeros(b, dtype=np.int64)
        self._start_episodes(np.ones(b, dtype=bool))
        return self.current()

    def reset_worlds(self, which):
        """
        Start the next episode in the worlds where ``which`` is True (e.g. those just done).

        :param which: ``(B,)`` bool.
        :return: a Reset for every world (the other worlds' observations are unchanged).
        """
        self._require_reset()
        which = np.asarray(which)
        if which.shape != (self.num_worlds,) or which.dtype != bool:
            raise ValueError(f'reset_worlds expects ({self.num_worlds},) bools, '
                             f'got {which.dtype} {which.shape}')
        self.episode[which] += np.uint64(1)
        self._start_episodes(which)
        return self.current()

    def _start_episodes(self, which):
        c = self.config
        idx = np.flatnonzero(which)
        if idx.size:
            keys = derive_keys(self._seed, self.world_ids[idx], self.episode[idx])
            self._keys[idx] = keys
            n, users, g = c.num_uavs, 2 * c.num_pairs, c.grid_cells()
            draw = uniform(keys, _INIT_STREAM, (g * g + 3 * n + 4 * users,)).T  # (D, b)
            cells = np.argsort(draw[:g * g], axis=0)[:n]  # (n, b): a random cell per UAV
            u = draw[g * g:g * g + 3 * n].reshape(3, n, -1)
            cell_size = c.area_size_m / g
            margin = c.collision_distance_m
            free = cell_size - 2 * margin
            self._pos[0][:, idx] = (cells % g) * cell_size + margin + free * u[0]
            self._pos[1][:, idx] = (cells // g) * cell_size + margin + free * u[1]
            self._pos[2][:, idx] = (c.altitude_min_m
                                    + (c.altitude_max_m - c.altitude_min_m) * u[2])
            rest = draw[g * g + 3 * n:].reshape(4, users, -1) * c.area_size_m
            self._users[0][:, idx] = rest[0]
            self._users[1][:, idx] = rest[1]
            self._users[2][:, idx] = c.user_height_m
            self._waypoints[:, :, idx] = rest[2:]
            self._energy[:, idx] = c.battery_capacity_j
            self._tau_stay[:, idx] = 0.0
            self._tx_power[:, idx] = 0.0
            self.step_count[idx] = 0
        self._refresh()

    # ------------------------------------------------------------------- step
    def step(self, actions):
        """
        Apply one action per UAV in every world and advance one step.

        :param actions: ``(B, N_U)`` integers in ``[0, num_actions)``:
            ``move * num_power_levels + power_level``.
        :return: a Step. Its ``info`` holds, per world: ``uplink_rate_bps``,
            ``downlink_rate_bps`` and ``pair_rate_bps`` ``(B, N_C)``, ``throughput_mbps``
            ``(B,)``, ``uav_throughput_mbps`` ``(B, N_U)``, ``assignment`` ``(B, N_C)`` (UAV
            index, -1 when unserved), ``pairs_per_uav`` ``(B, N_U)``, ``collision`` ``(B,)``
            bool, ``collision_penalty``, ``flight_penalty``, ``cooperation`` ``(B,)``,
            ``jammer_distance_m`` and ``energy_j`` ``(B, N_U)``, ``applied_actions`` and
            ``masked`` ``(B, N_U)``, and the weighted reward terms ``reward_throughput``,
            ``reward_cooperation``, ``reward_collision``, ``reward_flight`` ``(B,)`` whose
            sum is R_t.
        :raises ValueError: for actions of the wrong shape, dtype or range (the world is
            left unchanged).
        """
        self._require_reset()
        actions = self._check_actions(actions)
        c = self.config
        safe, masked = apply_mask(actions, self._mask, self.num_power_levels)
        move = (safe // self.num_power_levels).T  # (N, B)
        power = self.power_levels[safe.T % self.num_power_levels]

        alive = self._energy > 0
        move = np.where(alive, move, 0)
        self._pos = self._pos + self.moves.T[:, move]
        extra = np.where(alive, self._extra_energy[move], 0.0)
        cost = np.where(alive, self._hover_energy, 0.0) + extra
        flight_penalty = extra.mean(axis=0) / self._max_extra
        self._energy = np.maximum(self._energy - cost, 0.0)
        self._tau_stay = np.where(move == 0, self._tau_stay + 1.0, 0.0)
        self._tx_power = np.where(alive, power, 0.0)
        self.step_count = self.step_count + 1
        self._move_users()
        self._refresh()
        radio = self._radio(alive)

        pair_dist = np.sqrt(self._d2_uu[self._upper])  # (pairs, B)
        collision = (pair_dist < c.collision_distance_m).any(axis=0)
        risk = np.clip((c.risk_distance_m - pair_dist)
                       / (c.risk_distance_m - c.collision_distance_m), 0.0, 1.0)
        collision_penalty = risk.sum(axis=0)
        if self.num_uavs > 1:
            spacing = np.tanh(np.sqrt(self._d2_uu.min(axis=1)) / c.ideal_spacing_m).mean(axis=0)
        else:
            spacing = np.ones(self.num_worlds)
        load = radio['pairs_per_uav']
        balance = (load > 0).sum(axis=0) / min(self.num_uavs, self.num_pairs)
        cooperation = 0.5 * (balance + spacing)

        w = self.reward_weights
        terms = {
            'reward_throughput': w['w_thr'] * radio['throughput_mbps'],
            'reward_cooperation': w['w_coop'] * cooperation,
            'reward_collision': -w['w_col'] * collision_penalty,
            'reward_flight': -w['w_fly'] * flight_penalty,
        }
        global_reward = (terms['reward_throughput'] + terms['reward_cooperation']
                         + terms['reward_collision'] + terms['reward_flight'])
        assign_bonus = np.minimum(load, self._fair_share) / self._fair_share
        individual = (w['alpha_thr'] * radio['uav_throughput_mbps']
                      + w['alpha_assign'] * assign_bonus
                      - w['alpha_col'] * collision_penalty)

        terminated = ~(self._energy > 0).any(axis=0)
        truncated = (self.step_count >= c.episode_length) & ~terminated
        info = {
            'uplink_rate_bps': radio['uplink'].T, 'downlink_rate_bps': radio['downlink'].T,
            'pair_rate_bps': radio['pair_rate'].T, 'throughput_mbps': radio['throughput_mbps'],
            'uav_throughput_mbps': radio['uav_throughput_mbps'].T,
            'assignment': radio['assignment'].T, 'pairs_per_uav': load.T,
            'collision': collision, 'collision_penalty': collision_penalty,
            'flight_penalty': flight_penalty, 'cooperation': cooperation,
            'jammer_distance_m': self.jammer_distance(), 'energy_j': self._energy.T.copy(),
            'applied_actions': safe, 'masked': masked, **terms,
        }
        return Step(self._obs, self._state, self._mask, global_reward, individual.T,
                    terminated, truncated, info)

    def _check_actions(self, actions):
        actions = np.asarray(actions)
        want = (self.num_worlds, self.num_uavs)
        if actions.shape != want:
            raise ValueError(f'actions must have shape {want} (worlds, UAVs), '
                             f'got {actions.shape}')
        if not np.issubdtype(actions.dtype, np.integer):
            if np.issubdtype(actions.dtype, np.floating) and np.isnan(actions).any():
                raise ValueError('actions contain NaN')
            raise ValueError(f'actions must be integers, got dtype {actions.dtype}')
        bad = (actions < 0) | (actions >= self.num_actions)
        if bad.any():
            world, uav = np.argwhere(bad)[0]
            raise ValueError(f'action {actions[world, uav]} of UAV {uav} in world {world} is '
                             f'outside [0, {self.num_actions})')
        return actions.astype(np.int64)

    def _move_users(self):
        """Random waypoint: move toward the waypoint; draw a new one on arrival."""
        speed = self.config.user_speed_m_per_step
        if speed <= 0:
            return
        delta = self._waypoints - self._users[:2]  # (2, 2C, B)
        dist = np.sqrt(delta[0] * delta[0] + delta[1] * delta[1])
        reached = dist <= speed
        scale = np.where(reached, 1.0, speed / np.maximum(dist, 1e-12))
        self._users[:2] += delta * scale
        if reached.any():
            fresh = uniform(self._keys, _WAYPOINT_STREAM + self.step_count,
                            (2, 2 * self.num_pairs)).transpose(1, 2, 0)
            self._waypoints = np.where(reached, fresh * self.config.area_size_m,
                                       self._waypoints)

    def _radio(self, alive):
        """Associate pairs with UAVs and compute every hop's rate (batch-last arrays)."""
        c = self.config
        n_pairs = self.num_pairs
        g_su, g_ud = self._gain_uw[:, :n_pairs], self._gain_uw[:, n_pairs:]  # (N_U, N_C, B)
        ul_signal = c.user_tx_power_w * g_su
        dl_signal = self._tx_power[:, None, :] * g_ud
        score = np.where(alive[:, None, :], np.minimum(ul_signal, dl_signal), -np.inf)
        if c.max_pairs_per_uav >= n_pairs:
            assignment = np.where(alive.any(axis=0), score.argmax(axis=0), -1)  # (N_C, B)
        else:
            assignment = self._assign_with_capacity(score)
        relays = assignment == self._uav_index  # (N_U, N_C, B) one-hot, none if unserved
        load = relays.sum(axis=1)  # (N_U, B)

        # Uplink: every other source is a co-channel interferer at the UAV.
        ul_interference = (ul_signal.sum(axis=1, keepdims=True) - ul_signal
                           + self._jam_uav[:, None, :])
        # Downlink: every other relaying UAV is a co-channel interferer at D_n.
        heard = np.where(load > 0, self._tx_power, 0.0)[:, None, :] * g_ud
        dl_interference = (heard.sum(axis=0, keepdims=True) - dl_signal * relays
                           + self._jam_dst[None])
        share = c.bandwidth_hz / np.maximum(load, 1)[:, None, :]
        ul_rate = channel.shannon_rate(
            share, channel.sinr(ul_signal, np.maximum(ul_interference, 0.0), c.noise_power_w))
        dl_rate = channel.shannon_rate(
            share, channel.sinr(dl_signal, np.maximum(dl_interference, 0.0), c.noise_power_w))
        uplink = (ul_rate * relays).sum(axis=0)  # (N_C, B); 0 where unserved
        downlink = (dl_rate * relays).sum(axis=0)
        pair_rate = channel.two_hop_rate(uplink, downlink)
        return {'uplink': uplink, 'downlink': downlink, 'pair_rate': pair_rate,
                'throughput_mbps': pair_rate.sum(axis=0) / 1e6,
                'uav_throughput_mbps': (pair_rate * relays).sum(axis=1) / 1e6,
                'assignment': assignment, 'pairs_per_uav': load}

    def _assign_with_capacity(self, score):
        """Pairs in index order each take their best UAV that still has capacity."""
        cols = np.arange(self.num_worlds)
        assignment = np.full((self.num_pairs, self.num_worlds), -1)
        load = np.zeros((self.num_uavs, self.num_worlds), dtype=np.int64)
        for n in range(self.num_pairs):
            open_score = np.where(load < self.config.max_pairs_per_uav, score[:, n], -np.inf)
            best = open_score.argmax(axis=0)
            ok = np.isfinite(open_score[best, cols])
            assignment[n] = np.where(ok, best, -1)
            load[best[ok], cols[ok]] += 1
        return assignment

    # ------------------------------------------------------------- observing
    def _refresh(self):
        """Recompute geometry, observations, state and mask at the current positions."""
        c = self.config
        b, n, k = self.num_worlds, self.num_uavs, c.obs_num_users
        pos, users = self._pos, self._users
        diff = pos[:, :, None, :] - pos[:, None, :, :]  # (3, N, N, B)
        d2_uu = diff[0] * diff[0] + diff[1] * diff[1] + diff[2] * diff[2]
        d2_uu[self._diagonal, self._diagonal] = np.inf
        self._d2_uu = d2_uu
        rel = users[:, None, :, :] - pos[:, :, None, :]  # (3, N, 2C, B)
        d2 = channel.squared_norm(rel, axis=0)  # (N, 2C, B)
        alpha, dmin = c.path_loss_exponent, c.min_link_distance_m
        self._gain_uw = channel.gain_from_squared_distance(d2, alpha, dmin)
        self._jam_uav = channel.jamming_interference(
            pos, self.jammers, c.jammer_power_w, alpha, dmin, axis=0)  # (N, B)
        self._jam_dst = channel.jamming_interference(
            users[:, self.num_pairs:], self.jammers, c.jammer_power_w, alpha, dmin,
            axis=0)  # (N_C, B)
        alive = self._energy > 0
        moves = move_mask(pos, alive, self.moves, c.area_size_m, c.altitude_min_m,
                          c.altitude_max_m, c.collision_distance_m, enabled=c.safety_mask)
        self._mask = action_mask(moves, self.num_power_levels)

        # K nearest users per UAV, sorted by distance (a sort along a contiguous last axis),
        # then gathered straight from the batch-last arrays by flat index.
        order = nearest_indices(d2.transpose(0, 2, 1), k)  # (N, B, K)
        flat = self._gather_base + order * b  # index into one (N, 2C, B) slab
        rel_k = rel.reshape(3, -1)[:, flat]  # (3, N, B, K)
        gain_db = channel.to_db(self._gain_uw.reshape(-1)[flat])  # (N, B, K)
        obs = np.empty((b, n, self.obs_dim), dtype=np.float32)
        obs[..., :3] = pos.transpose(2, 1, 0)
        obs[..., 3] = self._energy.T
        obs[..., 4] = self._tau_stay.T
        per_user = obs[..., 5:].reshape(b, n, k, 4)
        per_user[..., :3] = rel_k.transpose(2, 1, 3, 0)
        per_user[..., 3] = gain_db.transpose(1, 0, 2)
        state = np.empty((b, self.state_dim), dtype=np.float32)
        state[:, :3 * n] = pos.transpose(2, 1, 0).reshape(b, -1)
        state[:, 3 * n:4 * n] = self._energy.T
        state[:, 4 * n:5 * n] = self._tau_stay.T
        state[:, 5 * n:] = users.transpose(2, 1, 0).reshape(b, -1)
        self._obs, self._state = obs, state

    def current(self):
        """Return the current observations, state and action masks (copies)."""
        self._require_reset()
        return Reset(self._obs.copy(), self._state.copy(), self._mask.copy())

    def jammer_distance(self):
        """Return each UAV's distance to its nearest jammer ``(B, N_U)`` in m."""
        self._require_reset()
        nearest = np.full((self.num_uavs, self.num_worlds), np.inf)
        for jammer in self.jammers:
            nearest = np.minimum(nearest, channel.distance(
                self._pos, jammer[:, None, None], axis=0))
        return nearest.T

    def snapshot(self):
        """Return positions and resources as batch-first arrays (for WorldState, plots)."""
        self._require_reset()
        users = self._users.transpose(2, 1, 0)
        return {
            'episode_step': self.step_count.copy(),
            'uav_positions': self._pos.transpose(2, 1, 0).copy(),
            'uav_energy': self._energy.T.copy(), 'uav_tau_stay': self._tau_stay.T.copy(),
            'uav_tx_power': self._tx_power.T.copy(),
            'source_positions': users[:, :self.num_pairs].copy(),
            'destination_positions': users[:, self.num_pairs:].copy(),
            'jammer_positions': self.jammers.copy(),
        }

    def place(self, uav_positions=None, source_positions=None, destination_positions=None):
        """
        Put UAVs and ground users at given positions (scripted scenarios, tests).

        Positions are batch-first, in m: ``(B, N_U, 3)`` for UAVs, ``(B, N_C, 3)`` for the
        users (their height is set to ``user_height_m``). Waypoints become the new user
        positions, so users stand still until they reach them (at once) and draw new ones.

        :raises ValueError: for a wrong shape, a non-finite value, or a position outside the
            area or the UAV altitude band (the world is left unchanged).
        :return: a Reset with the observations, state and masks at the new positions.
        """
        self._require_reset()
        c = self.config
        b, n, p = self.num_worlds, self.num_uavs, self.num_pairs
        checked = {}
        for name, value, count in (('uav_positions', uav_positions, n),
                                   ('source_positions', source_positions, p),
                                   ('destination_positions', destination_positions, p)):
            if value is None:
                continue
            value = np.asarray(value, dtype=float)
            if value.shape != (b, count, 3):
                raise ValueError(f'{name} must have shape {(b, count, 3)}, got {value.shape}')
            if not np.isfinite(value).all():
                raise ValueError(f'{name} contains NaN or infinity')
            xy = value[..., :2]
            if (xy < 0).any() or (xy > c.area_size_m).any():
                raise ValueError(f'{name} puts a node outside the {c.area_size_m} m area')
            if name == 'uav_positions' and ((value[..., 2] < c.altitude_min_m).any()
                                            or (value[..., 2] > c.altitude_max_m).any()):
                raise ValueError(f'{name} puts a UAV outside the altitude band '
                                 f'[{c.altitude_min_m}, {c.altitude_max_m}] m')
            checked[name] = value.transpose(2, 1, 0)
        if 'uav_positions' in checked:
            self._pos = checked['uav_positions'].copy()
        for name, users in (('source_positions', slice(0, p)),
                            ('destination_positions', slice(p, 2 * p))):
            if name in checked:
                self._users[:2, users] = checked[name][:2]
                self._users[2, users] = c.user_height_m
                self._waypoints[:, users] = checked[name][:2]
        self._refresh()
        return self.current()

    def set_reward_weights(self, weights):
        """Take reward weights (e.g. from the curriculum); unknown or bad values are errors."""
        unknown = set(weights) - set(WEIGHT_NAMES)
        if unknown:
            raise ValueError(f'unknown reward weight {sorted(unknown)[0]!r}')
        for key, value in weights.items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f'reward weight {key} must be finite and >= 0, got {value}')
        self.reward_weights = {**self.reward_weights,
                               **{k: float(v) for k, v in weights.items()}}

    def _require_reset(self):
        if self._seed is None:
            raise RuntimeError('call reset(seed) before using the world')
