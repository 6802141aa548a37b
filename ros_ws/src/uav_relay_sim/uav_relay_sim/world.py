"""
The relay world under jamming as a batched numpy simulator: B independent worlds at once.

Every array has the worlds on its first axis (``(B, ...)``); B = 1 is a valid world. A step
applies the safety mask to the actions, moves the UAVs and the ground users, associates
each ground pair with a UAV relay, computes the two-hop rates through the channel model
(``uav_relay_sim.channel``) and the rewards of the paper. Randomness is counter-based
(``uav_relay_sim.counter_rng``): world b's episodes depend only on (seed, b), so stepping
B worlds together gives exactly the results of stepping each alone. ``RelayWorld(...,
kernel='numba')`` (or ``UAV_WORLD_KERNEL=numba``) steps the same model through
``uav_relay_sim.world_kernel``, compiled; the numpy code here is the reference and the default.

Choices the paper leaves open, all set in ``WorldConfig``:

* Association: each pair goes to the UAV with the best interference-free bottleneck signal
  ``min(P_user G(S_n, u), P_u G(u, D_n))``, pairs in index order, at most
  ``max_pairs_per_uav`` per UAV; a UAV shares W equally among its pairs (FDMA).
* Co-channel interference: every UAV reuses the whole band (reuse factor 1), uplinks in
  one band and downlinks in another. A UAV's own pairs are on orthogonal sub-bands (FDMA),
  so at a UAV the interferers are the sources of pairs relayed by other UAVs, and at D_n
  the other relaying UAVs; each is heard at full power (a conservative bound: the overlap
  of unequal sub-bands is not modelled). A UAV relaying no pair does not transmit.
* Mobility: ground users move by random waypoint at ``user_speed_m_per_step``; with
  ``user_mobility: convoy`` each destination D_n instead rides at ``convoy_spacing_m`` from
  its source S_n (a heading drawn per episode), clipped to the area, as a vehicle pair.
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

import importlib.util
import math
import os
from typing import NamedTuple

import numpy as np
from uav_common.reward_terms import WEIGHT_NAMES, weighted_rewards
from uav_common.world_config import WORLD_KERNELS, WorldConfig
from uav_relay_sim import channel
from uav_relay_sim.counter_rng import derive_keys, uniform, uniform_at
from uav_relay_sim.safety import apply_mask
from uav_relay_sim.world_constants import packing, WorldConstants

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


class RelayWorld:
    """
    B independent worlds of N_U UAV relays, N_C ground pairs and J static jammers.

    The public API is batch-first (``(B, ...)``). Inside, arrays are batch-last
    (``(3, N, B)`` positions, ``(N, B)`` energies) so numpy's inner loops run over the
    worlds: that layout is what makes one call over 256 worlds cost little more than one.
    """

    def __init__(self, config, num_worlds=1, kernel=None, threads=None):
        """
        Create the worlds; call ``reset`` before ``step``.

        :param config: a WorldConfig.
        :param num_worlds: B, the number of independent worlds stepped together.
        :param kernel: how a step is computed: ``'numpy'`` (this module's arrays, the
            reference and the default: every committed result was made with it),
            ``'numba'`` (``uav_relay_sim.world_kernel``, compiled: the same trajectories,
            rewards equal to 1e-12, see there) or ``'auto'`` (numba where it is installed).
            None takes ``$UAV_WORLD_KERNEL`` where it is set (which every node of a mission
            inherits, so the graph and an in-process run agree), else the config's
            ``world.kernel`` (``'numpy'`` by default).
        :param threads: threads that share a compiled step's blocks of worlds (from two
            full blocks, ``2 * world_kernel.BLOCK`` worlds, on): the same bits with any
            count. None takes ``$UAV_WORLD_THREADS``, else 2 where two CPUs are usable.
        """
        if not isinstance(num_worlds, int) or isinstance(num_worlds, bool) or num_worlds < 1:
            raise ValueError(f'num_worlds must be an integer >= 1, got {num_worlds!r}')
        self.kernel = choose_kernel(kernel, getattr(config, 'kernel', 'numpy'))
        self.threads = choose_threads(threads)
        self.config = config
        self.num_worlds = num_worlds
        c = config
        # Worked out once, read by both step paths (the compiled one packs them).
        k = self.constants = WorldConstants.from_config(config)
        self.layout = k.layout
        self.num_uavs, self.num_pairs = c.num_uavs, c.num_pairs
        self.num_power_levels = len(k.power_levels)
        self.num_actions = c.num_actions
        self.obs_dim, self.state_dim = k.layout.obs_dim, k.layout.state_dim
        self.moves, self.power_levels, self.jammers = k.moves, k.power_levels, k.jammers
        self.reward_weights = {name: float(getattr(c, name)) for name in WEIGHT_NAMES}
        self._extra_energy, self._move_cost = k.extra_energy, k.move_cost
        self._max_extra, self._move_rule, self._fair_share = (k.max_extra, k.move_rule,
                                                              k.fair_share)
        self._jammer_power, self._convoy = k.jammer_power, k.convoy
        self._move_table = np.ascontiguousarray(self.moves.T)  # (3, 7)
        self._uav_index = np.arange(c.num_uavs)[:, None, None]
        # The jammers' positions in every world, (3, J, B): origins of links like the UAVs.
        self._jammer_origins = np.repeat(self.jammers.T[:, :, None], num_worlds, axis=2)
        self._init_indices(num_worlds)
        self._seed = None
        self._compiled = None
        self._pool = None  # (pid, ThreadPoolExecutor) of the threads sharing the blocks
        if self.kernel == 'numba':
            from uav_relay_sim import world_kernel
            self._kernel_module = world_kernel
            self._compiled = world_kernel.pack_constants(k)
            self._wide = num_worlds // world_kernel.BLOCK * world_kernel.BLOCK
            self.threads = min(self.threads, self._wide // world_kernel.BLOCK) or 1
        self._weight_vector = np.array([self.reward_weights[k] for k in WEIGHT_NAMES])

    def _init_indices(self, b):
        """
        Precompute the flat indices the refresh and the step gather with.

        The geometry is one C-contiguous ``(3, O, M, B)`` array of offsets from each origin
        (the N_U UAVs, then the J jammers) to every node (the 2 N_C ground users, then the
        UAVs); flat indices into it and into its ``(O, M, B)`` squared distances and gains
        replace multi-array fancy indexing.
        """
        n, users = self.num_uavs, 2 * self.num_pairs
        m, origins = users + n, n + len(self.jammers)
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
        self._rel_base = np.repeat(base, self.config.obs_num_users, axis=3)
        # The extended o_i: each user's partner (S_n <-> D_n), and the M nearest UAVs as nodes
        # (users + j) of the same offsets, (3, B, N, M).
        self._partner = self.constants.partner
        self._uav_rel_base = np.repeat(base, self.config.obs_uavs, axis=3) + users * b
        self._packed_uav = np.empty((b, n, n), dtype=np.int64)
        # Action mask (B, N, A) from the move mask (7, N, B): action a is move a // P.
        bb, nn, aa = np.meshgrid(world, uav, np.arange(self.num_actions), indexing='ij')
        self._mask_index = ((aa // self.num_power_levels) * n + nn) * b + bb
        self._stay_allowed = np.ones((1, n, b), dtype=bool)
        # (b, i) -> b * N * A + i * A: where world b's UAV i's actions start in the mask.
        self._mask_base = np.arange(b * n).reshape(b, n) * self.num_actions
        self._packed = np.empty((b, n, users), dtype=np.int64)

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
        # Position, energy and tau_stay of each UAV in one (5, N, B) array, the first five
        # entries of its observation, so that they go into it in one copy; all updates are
        # in place.
        self._uav = np.zeros((5, n, b))
        self._pos, self._energy, self._tau_stay = self._uav[:3], self._uav[3], self._uav[4]
        self._users = np.zeros((3, users, b))
        self._waypoints = np.zeros((2, users, b))
        self._tx_power = np.zeros((n, b))
        self._convoy_offset = np.zeros((2, self.num_pairs, b))  # D_n - S_n (convoy mobility)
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
            if self._convoy:  # a heading per pair from D_n's own draw (its x slot)
                heading = 2 * math.pi * rest[0, self.num_pairs:] / c.area_size_m
                self._convoy_offset[:, :, idx] = c.convoy_spacing_m * np.stack(
                    (np.cos(heading), np.sin(heading)))
                self._follow_sources()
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
        if self._compiled is not None:
            return self._step_compiled(actions)
        alive = self._alive  # at the start of the step, as the mask was computed
        any_alive = self._any_alive
        safe, masked, flight_penalty = self._fly(actions, alive)
        self.step_count = self.step_count + 1
        self._move_users()
        self._refresh()
        radio = self._radio(alive, any_alive)
        collision, collision_penalty, cooperation = self._safety_and_cooperation(radio)
        global_terms, individual_terms = self._reward_terms(
            alive, radio, cooperation, collision_penalty, flight_penalty)
        w = self.reward_weights
        global_reward, individual = weighted_rewards(global_terms, individual_terms, w)
        terms = {
            'reward_throughput': w['w_thr'] * radio['throughput_mbps'],
            'reward_cooperation': w['w_coop'] * cooperation,
            'reward_collision': -w['w_col'] * collision_penalty,
            'reward_flight': -w['w_fly'] * flight_penalty,
        }
        terminated = ~self._any_alive
        truncated = (self.step_count >= self.config.episode_length) & self._any_alive
        info = {
            'uplink_rate_bps': radio['uplink'].T, 'downlink_rate_bps': radio['downlink'].T,
            'pair_rate_bps': radio['pair_rate'].T, 'throughput_mbps': radio['throughput_mbps'],
            'uav_throughput_mbps': radio['uav_throughput_mbps'].T,
            'assignment': radio['assignment'].T, 'pairs_per_uav': radio['pairs_per_uav'].T,
            'collision': collision, 'collision_penalty': collision_penalty,
            'flight_penalty': flight_penalty, 'cooperation': cooperation,
            'jammer_distance_m': self.jammer_distance(), 'energy_j': self._energy.T.copy(),
            'applied_actions': safe, 'masked': masked, **terms,
            'global_terms': global_terms, 'individual_terms': individual_terms,
        }
        return Step(self._obs, self._state, self._mask, global_reward, individual,
                    terminated, truncated, info)

    def _step_compiled(self, actions):
        """``step`` through ``world_kernel.step``: the same outcome, Step and info."""
        self.step_count = self.step_count + 1
        kernel = self._kernel_module.step if self.threads == 1 else self._step_threads
        (self._obs, self._state, self._mask, self._jammer_d2, any_alive, truncated,
         global_reward, individual, global_terms, individual_terms, safe, masked, uplink,
         downlink, pair_rate, throughput, uav_throughput, assignment, load, collision,
         collision_penalty, cooperation, flight_penalty, weighted, jammer_distance,
         energy) = kernel(
            *self._compiled, self.power_levels, self._weight_vector, self._uav, self._users,
            self._waypoints, self._convoy_offset, self._tx_power, self._keys,
            self.step_count, actions, self._mask)
        info = {
            'uplink_rate_bps': uplink, 'downlink_rate_bps': downlink,
            'pair_rate_bps': pair_rate, 'throughput_mbps': throughput,
            'uav_throughput_mbps': uav_throughput, 'assignment': assignment,
            'pairs_per_uav': load, 'collision': collision,
            'collision_penalty': collision_penalty, 'flight_penalty': flight_penalty,
            'cooperation': cooperation, 'jammer_distance_m': jammer_distance,
            'energy_j': energy, 'applied_actions': safe, 'masked': masked,
            'reward_throughput': weighted[0], 'reward_cooperation': weighted[1],
            'reward_collision': weighted[2], 'reward_flight': weighted[3],
            'global_terms': global_terms, 'individual_terms': individual_terms,
        }
        return Step(self._obs, self._state, self._mask, global_reward, individual,
                    ~any_alive, truncated, info)

    def _step_threads(self, F, K, MOVES, RULE, JAMMERS, power_levels, weights, uav, users,
                      waypoints, convoy_offset, tx_power, keys, step_count, actions, mask):
        """
        ``world_kernel.step`` with its full blocks shared by ``self.threads`` threads.

        The kernel releases the GIL, and each block writes only its own worlds, so the
        threads' ranges of blocks give ``step``'s bits in any order.
        """
        k = self._kernel_module
        safe, masked, flight, alive, out = k.step_start(
            F, K, MOVES, power_levels, uav, users, waypoints, convoy_offset, tx_power, keys,
            step_count, actions, mask)
        common = (F, K, MOVES, RULE, JAMMERS, weights, uav, users, tx_power, step_count,
                  alive, flight)
        blocks = self._wide // k.BLOCK
        bounds = [k.BLOCK * (blocks * t // self.threads) for t in range(self.threads + 1)]
        pool = self._thread_pool()
        others = [pool.submit(k.step_blocks, *common, first, stop, out)
                  for first, stop in zip(bounds[1:-1], bounds[2:])]
        k.step_blocks(*common, bounds[0], bounds[1], out)
        for other in others:
            other.result()
        return k.step_finish(*common, self._wide, out, safe, masked)

    def _thread_pool(self):
        """Return this process's pool of ``threads - 1`` helpers (a fork makes a new one)."""
        if self._pool is None or self._pool[0] != os.getpid():
            from concurrent.futures import ThreadPoolExecutor
            self._pool = (os.getpid(), ThreadPoolExecutor(self.threads - 1,
                                                          thread_name_prefix='world'))
        return self._pool[1]

    def _fly(self, actions, alive):
        """
        Mask the actions, move the UAVs and pay their flight energy (motion and energy).

        :return: ``(applied actions (B, N), masked (B, N), P_fly (B,))``.
        """
        # The safety mask: a masked action becomes Stay at the chosen power level.
        safe, masked = apply_mask(actions, self._mask, self.num_power_levels,
                                  row_offsets=self._mask_base)
        move, level = np.divmod(safe, self.num_power_levels)
        # (N, B). The mask only lets a UAV with an empty battery stay, so no alive test here.
        move = move.T
        power = self.power_levels[level.T]
        np.add(self._pos, self._move_table[:, move], out=self._pos)
        extra = self._extra_energy[move]
        flight_penalty = extra.sum(axis=0) / self.num_uavs / self._max_extra  # mean over UAVs
        # An empty battery stays empty: max(0 - cost, 0) = 0, as the cost is >= 0.
        np.subtract(self._energy, self._move_cost[move], out=self._energy)
        np.maximum(self._energy, 0.0, out=self._energy)
        self._tau_stay += 1.0
        self._tau_stay *= move == 0  # 0 after any move
        self._tx_power = np.where(alive, power, 0.0)
        return safe, masked, flight_penalty

    def _safety_and_cooperation(self, radio):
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

    def _reward_terms(self, alive, radio, cooperation, collision_penalty, flight_penalty):
        """
        Return the unweighted reward terms (``reward_terms.GLOBAL_TERMS``, ``INDIVIDUAL_TERMS``).

        :return: ``(global terms (B, 4), individual terms (B, N, 3))``.
        """
        assign_bonus = np.minimum(radio['pairs_per_uav'], self._fair_share) / self._fair_share
        if self.config.credit == 'marginal':
            credit = self._marginal_throughput(alive, radio['throughput_mbps'])
        else:
            credit = radio['uav_throughput_mbps']
        global_terms = np.stack((radio['throughput_mbps'], cooperation, collision_penalty,
                                 flight_penalty), axis=-1)  # (B, 4)
        individual_terms = np.stack((credit.T, assign_bonus.T, np.broadcast_to(
            collision_penalty, (self.num_uavs, self.num_worlds)).T), axis=-1)  # (B, N, 3)
        return global_terms, individual_terms

    def _marginal_throughput(self, alive, throughput):
        """
        Each UAV's marginal contribution: team throughput minus it without that UAV.

        The N counterfactual worlds ("UAV i silent") are one ``_radio`` call over N copies
        of the batch side by side (column ``i * B + b``): every operation there works per
        column, so each column is computed exactly as a call of its own would.
        """
        n, b = self.num_uavs, self.num_worlds
        without = np.repeat(alive[:, None, :], n, axis=1)  # (N_U, copy i, B)
        without[np.arange(n), np.arange(n)] = False
        without = without.reshape(n, n * b)
        rest = self._radio(without, without.any(axis=0), copies=n)['throughput_mbps']
        return throughput - rest.reshape(n, b)

    def _check_actions(self, actions):
        actions = np.asarray(actions)
        want = (self.num_worlds, self.num_uavs)
        if actions.shape != want:
            raise ValueError(f'actions must have shape {want} (worlds, UAVs), '
                             f'got {actions.shape}')
        if actions.dtype.kind not in 'iu':  # np.issubdtype(dtype, np.integer), faster
            if np.issubdtype(actions.dtype, np.floating) and np.isnan(actions).any():
                raise ValueError('actions contain NaN')
            raise ValueError(f'actions must be integers, got dtype {actions.dtype}')
        checked = np.ascontiguousarray(actions, dtype=np.int64)  # no copy if so already: read only
        if self._compiled is not None:  # a compiled loop: numpy's max() costs ~3 us at B = 1
            outside = self._kernel_module.first_outside(checked, self.num_actions) >= 0
        else:  # one pass for both bounds: a negative int64 read as uint64 is >= 2^63
            outside = checked.view(np.uint64).max() >= self.num_actions
        if outside:
            bad = (actions < 0) | (actions >= self.num_actions)
            world, uav = np.argwhere(bad)[0]
            raise ValueError(f'action {actions[world, uav]} of UAV {uav} in world {world} is '
                             f'outside [0, {self.num_actions})')
        return checked

    def _move_users(self):
        """Random waypoint: move toward the waypoint; draw a new one on arrival."""
        speed = self.config.user_speed_m_per_step
        if speed <= 0:
            return
        xy = self._users[:2]
        delta = self._waypoints - xy  # (2, 2C, B)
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
            fresh = uniform_at(self._keys[world], _WAYPOINT_STREAM + self.step_count[world],
                               slots)
            self._waypoints[:, user, world] = fresh * self.config.area_size_m
        if self._convoy:
            self._follow_sources()

    def _follow_sources(self):
        """Convoy mobility: put each D_n at its offset from S_n, clipped to the area."""
        p = self.num_pairs
        np.clip(self._users[:2, :p] + self._convoy_offset, 0.0, self.config.area_size_m,
                out=self._users[:2, p:])

    def _radio(self, alive, any_alive, copies=1):
        """
        Associate pairs with UAVs and compute every hop's rate (batch-last arrays).

        :param alive: ``(N_U, copies * B)``: who may relay, per column.
        :param copies: how many copies of the batch's geometry lie side by side in the
            columns (``_marginal_throughput``'s counterfactuals); 1 for the world itself.
        """
        c = self.config
        n_pairs = self.num_pairs
        n = self.num_uavs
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
        score = np.where(alive[:, None, :], np.minimum(ul_signal, dl_signal), -np.inf)
        if c.max_pairs_per_uav >= n_pairs:
            assignment = np.where(any_alive, score.argmax(axis=0), -1)  # (N_C, B)
        else:
            assignment = self._assign_with_capacity(score)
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

    # ------------------------------------------------------------- observing
    def _refresh(self):
        """Recompute geometry, observations, state and mask at the current positions."""
        if self._compiled is not None:
            self._obs, self._state, self._mask, self._jammer_d2, _ = \
                self._kernel_module.observe(*self._compiled, self._uav, self._users)
            return
        c = self.config
        b, n, k = self.num_worlds, self.num_uavs, c.obs_num_users
        p, users = self.num_pairs, 2 * self.num_pairs
        pos = self._pos
        # Offsets from each origin (the UAVs, then the jammers) to every node (the ground
        # users, then the UAVs): (3, N + J, 2C + N, B). One pass gives the user links, the
        # UAV-UAV geometry and the jamming links.
        nodes = np.concatenate((self._users, pos), axis=1)
        origins = np.concatenate((pos, self._jammer_origins), axis=1)
        offsets = nodes[:, None, :, :] - origins[:, :, None, :]
        d2 = channel.squared_norm(offsets, axis=0)  # (N + J, 2C + N, B)
        d2.reshape(-1)[self._self_flat] = np.inf  # a UAV is not its own neighbour
        self._d2, self._d2_uu = d2, d2[:n, users:]
        self._jam_d2_uav = d2[n:, users:]  # (J, N, B) for jammer_distance
        alpha, dmin = c.path_loss_exponent, c.min_link_distance_m
        gain = channel.gain_from_squared_distance(d2, alpha, dmin)
        self._gain = gain
        # Jamming at the destinations and the UAVs (nodes C on), (C + N, B).
        jam = channel.received_jamming(gain[n:, p:], self._jammer_power)
        self._jam_dst, self._jam_uav = jam[:p], jam[p:]
        alive = self._energy > 0
        self._alive, self._any_alive = alive, alive.any(axis=0)
        moves = self._move_rule.allowed_moves(pos, alive, offsets[:, :n, users:], self._d2_uu)
        moves = np.concatenate((self._stay_allowed, moves))  # Stay, at any power
        self._mask = moves.reshape(-1)[self._mask_index]

        layout = self.layout
        obs = np.empty((b, n, self.obs_dim), dtype=np.float32)
        obs[..., :layout.own] = self._uav.transpose(2, 1, 0)  # position, energy, tau_stay
        if c.obs_mode == 'pairs':
            self._pair_observation(obs, offsets, gain)
        else:
            # K nearest users per UAV, sorted by distance (a sort along a contiguous last
            # axis), then gathered by flat index straight into the (B, N, K, .) layout.
            order = nearest_indices(d2[:n, :users].transpose(2, 0, 1), k, out=self._packed)
            if c.obs_order == 'index':  # the same K users, listed S_1..S_C, D_1..D_C
                order.sort(axis=-1)
            at = order * b
            at = at[None] + self._rel_base  # (3, B, N, K)
            rel_k = offsets.reshape(-1)[at]
            gain_k = gain.reshape(-1)[at[0]]  # (B, N, K)
            per_user = obs[..., layout.user_at:layout.extended_at].reshape(b, n, k, 4)
            per_user[..., :3] = rel_k.transpose(1, 2, 3, 0)
            per_user[..., 3] = channel.to_db(gain_k)
            if c.obs_mode == 'extended':
                self._extend_observation(obs, order, offsets)
        state = np.empty((b, self.state_dim), dtype=np.float32)
        state[:, :layout.energy_at].reshape(b, n, 3)[...] = pos.transpose(2, 1, 0)
        state[:, layout.energy_at:layout.users_at].reshape(b, 2, n)[...] = \
            self._uav[3:].transpose(2, 0, 1)
        state[:, layout.users_at:].reshape(b, users, 3)[...] = self._users.transpose(2, 1, 0)
        self._obs, self._state = obs, state

    def _extend_observation(self, obs, order, offsets):
        """Fill the extended part of o_i: user roles, their partners, the M nearest UAVs."""
        b, n, k = self.num_worlds, self.num_uavs, self.config.obs_num_users
        start = self.layout.extended_at
        per_user = obs[..., start:start + 4 * k].reshape(b, n, k, 4)
        per_user[..., 0] = np.where(order < self.num_pairs, 1.0, -1.0)
        flat = offsets.reshape(-1)
        partner = self._partner[order] * b + self._rel_base  # (3, B, N, K)
        per_user[..., 1:] = flat[partner].transpose(1, 2, 3, 0)
        self._nearest_uavs(obs, offsets)

    def _pair_observation(self, obs, offsets, gain):
        """
        Fill the 'pairs' o_i: every pair's PAIR_FEATURES, the nearest midpoint first.

        A UAV then finds the pair it would fly to in the first entry (Safe-Greedy's choice,
        which a 64x64 actor imitated to 73 % from this layout and 29 % from the extended
        o_i's pair-index layout, where it has to compute the distances and their argmin).
        """
        b, n, p = self.num_worlds, self.num_uavs, self.num_pairs
        rel = offsets[:, :n, :2 * p]  # (3, N, 2C, B): UAV -> every ground user
        src, dst = rel[:, :, :p], rel[:, :, p:]
        mid = 0.5 * (src + dst)
        horizontal = np.sqrt(mid[0] * mid[0] + mid[1] * mid[1])  # (N, C, B)
        db = channel.to_db(gain[:n, :2 * p])
        features = np.concatenate((mid, horizontal[None], src, dst, db[None, :, :p],
                                   db[None, :, p:]), axis=0)  # (F, N, C, B)
        order = nearest_indices(horizontal.transpose(0, 2, 1), p).transpose(0, 2, 1)
        features = np.take_along_axis(features, order[None], axis=2)
        width = features.shape[0] * p
        at = self.layout.pair_at
        obs[..., at:at + width] = features.transpose(3, 1, 2, 0).reshape(b, n, width)
        self._nearest_uavs(obs, offsets)

    def _nearest_uavs(self, obs, offsets):
        """Fill the last 3 M numbers of o_i: dx, dy, dz of the M nearest other UAVs."""
        b, n, m = self.num_worlds, self.num_uavs, self.config.obs_uavs
        if m:
            nearest = nearest_indices(self._d2_uu.transpose(2, 0, 1), m, out=self._packed_uav)
            at = nearest * b + self._uav_rel_base  # (3, B, N, M)
            obs[..., self.layout.uav_at:] = offsets.reshape(-1)[at].transpose(
                1, 2, 3, 0).reshape(b, n, 3 * m)

    def current(self):
        """Return the current observations, state and action masks (copies)."""
        self._require_reset()
        return Reset(self._obs.copy(), self._state.copy(), self._mask.copy())

    def jammer_distance(self):
        """Return each UAV's distance to its nearest jammer ``(B, N_U)`` in m."""
        self._require_reset()
        if self._compiled is not None:  # inf without jammers, as below
            return np.sqrt(self._jammer_d2)
        if not len(self.jammers):
            return np.full((self.num_worlds, self.num_uavs), np.inf)
        nearest = self._jam_d2_uav[0]  # squared distances from the last refresh
        for squared in self._jam_d2_uav[1:]:
            nearest = np.minimum(nearest, squared)
        return np.sqrt(nearest).T  # the square root keeps the minimum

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
            self._pos[...] = checked['uav_positions']
        for name, users in (('source_positions', slice(0, p)),
                            ('destination_positions', slice(p, 2 * p))):
            if name in checked:
                self._users[:2, users] = checked[name][:2]
                self._users[2, users] = c.user_height_m
                self._waypoints[:, users] = checked[name][:2]
        self._refresh()
        return self.current()

    _STATE_ARRAYS = ('world_ids', 'episode', '_keys', '_uav', '_users', '_waypoints',
                     '_tx_power', 'step_count', '_convoy_offset')

    def state_dict(self):
        """Return everything that determines the worlds' future, as arrays and plain values."""
        self._require_reset()
        state = {name.lstrip('_'): getattr(self, name).copy() for name in self._STATE_ARRAYS}
        state.update(seed=self._seed, reward_weights=dict(self.reward_weights))
        return state

    def load_state_dict(self, state):
        """
        Restore what ``state_dict`` returned (for a world of the same config and size).

        :raises ValueError: if an array is missing or of another shape.
        """
        if self._seed is None:
            self.reset(int(state['seed']))
        for name in self._STATE_ARRAYS:
            key = name.lstrip('_')
            current = getattr(self, name)
            if key == 'convoy_offset' and key not in state and not self._convoy:
                continue  # a state saved before convoy mobility existed: all zero then
            value = np.asarray(state[key]) if key in state else None
            if value is None or value.shape != current.shape:
                raise ValueError(f'world state {key}: expected shape {current.shape}, got '
                                 f'{None if value is None else value.shape}')
            current[...] = value  # in place: position, energy and tau_stay are views
        self._seed = int(state['seed'])
        self.set_reward_weights(state['reward_weights'])
        self._refresh()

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
        self._weight_vector = np.array([self.reward_weights[k] for k in WEIGHT_NAMES])

    def _require_reset(self):
        if self._seed is None:
            raise RuntimeError('call reset(seed) before using the world')


KERNELS = WORLD_KERNELS


def choose_threads(threads):
    """
    Resolve ``RelayWorld``'s threads argument to a count.

    None takes ``$UAV_WORLD_THREADS``, else 2 where two CPUs are usable, else 1.

    :raises ValueError: for anything but an integer >= 1 (naming ``$UAV_WORLD_THREADS`` if
        it came from there).
    """
    source = 'threads'
    if threads is None:
        threads, source = os.environ.get('UAV_WORLD_THREADS'), '$UAV_WORLD_THREADS'
        if threads is None:
            return min(2, len(os.sched_getaffinity(0)))
        try:
            threads = int(threads)
        except ValueError:
            raise ValueError(f'{source} must be an integer >= 1, got {threads!r}') from None
    if not isinstance(threads, int) or isinstance(threads, bool) or threads < 1:
        raise ValueError(f'{source} must be an integer >= 1, got {threads!r}')
    return threads


def choose_kernel(kernel, configured='numpy'):
    """
    Resolve ``RelayWorld``'s kernel argument to ``'numba'`` or ``'numpy'``.

    :param kernel: the argument; None takes ``$UAV_WORLD_KERNEL`` where it is set, else
        ``configured``.
    :param configured: the world's ``world.kernel``.
    :raises ValueError: for an unknown kernel (naming ``$UAV_WORLD_KERNEL`` if it came from
        there), or ``'numba'`` without numba installed.
    """
    source = 'kernel'
    if kernel is None and 'UAV_WORLD_KERNEL' in os.environ:
        kernel, source = os.environ['UAV_WORLD_KERNEL'], '$UAV_WORLD_KERNEL'
    elif kernel is None:
        kernel, source = configured, 'world.kernel'
    if kernel not in KERNELS:
        raise ValueError(f'{source} must be one of {", ".join(KERNELS)}, got {kernel!r}')
    if kernel == 'numpy':
        return kernel
    if importlib.util.find_spec('numba') is None:  # found, not imported: that takes ~0.7 s
        if kernel == 'numba':
            raise ValueError(f'{source} is numba, but numba is not installed')
        return 'numpy'
    return 'numba'


def warm_kernel():
    """Compile every kernel of the numba step (or load numba's cache): step small worlds."""
    from uav_relay_sim import world_kernel
    world = RelayWorld(WorldConfig(credit='marginal', obs_mode='extended',
                                   user_mobility='convoy'), 2, kernel='numba')
    world.reset(0)
    world.step(np.zeros((2, world.num_uavs), dtype=np.int64))
    wide = RelayWorld(world.config, 2 * world_kernel.BLOCK + 1, kernel='numba',
                      threads=2)  # step_blocks
    wide.reset(0)
    wide.step(np.zeros((2 * world_kernel.BLOCK + 1, world.num_uavs), dtype=np.int64))
    world_kernel.first_outside(np.zeros((1, 1), dtype=np.int64), 1)


if __name__ == '__main__':  # scripts/setup.sh: compile once, so no mission waits for it
    warm_kernel()
