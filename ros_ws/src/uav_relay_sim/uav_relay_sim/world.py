"""
The relay world under jamming as a batched numpy simulator: B independent worlds at once.

Every array has the worlds on its first axis (``(B, ...)``); B = 1 is a valid world. A step
applies the safety mask to the actions, moves the UAVs and the ground users, associates
each ground pair with a UAV relay, computes the two-hop rates through the channel model
(``uav_relay_sim.channel``) and the rewards of the paper. Randomness is counter-based
(``uav_relay_sim.counter_rng``): world b's episodes depend only on (seed, b), so stepping
B worlds together gives exactly the results of stepping each alone.

``RelayWorld`` holds the state (``world_state``), checks every argument and hands the
physics to a backend (``world_backend.WorldBackend``): ``world_numpy``, the reference and
the default, or, with ``RelayWorld(..., kernel='numba')`` (or ``UAV_WORLD_KERNEL=numba``),
the compiled ``world_kernel`` (numba). Both read the constants worked out once from the
WorldConfig (``world_constants.WorldConstants``) and its ``ObservationLayout``.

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

import numpy as np
from uav_common.reward_terms import WEIGHT_NAMES
from uav_common.world_config import WORLD_KERNELS
from uav_relay_sim.world_backend import KernelBackend
from uav_relay_sim.world_constants import WorldConstants
from uav_relay_sim.world_numpy import nearest_indices, NumpyBackend
from uav_relay_sim.world_state import WorldState
from uav_relay_sim.world_step import Reset, Step

__all__ = ['choose_kernel', 'choose_threads', 'KERNELS', 'nearest_indices', 'RelayWorld',
           'Reset', 'Step']


class RelayWorld:
    """
    B independent worlds of N_U UAV relays, N_C ground pairs and J static jammers.

    The public API is batch-first (``(B, ...)``). Inside, the state's arrays are batch-last
    (``world_state.WorldState``), so that the backend's inner loops run over the worlds.
    """

    def __init__(self, config, num_worlds=1, kernel=None, threads=None):
        """
        Create the worlds; call ``reset`` before ``step``.

        :param config: a WorldConfig.
        :param num_worlds: B, the number of independent worlds stepped together.
        :param kernel: how a step is computed: ``'numpy'`` (``world_numpy``, the reference
            and the default: every committed result was made with it), ``'numba'``
            (``uav_relay_sim.world_kernel``, compiled: the same trajectories, rewards equal
            to 1e-12, see there) or ``'auto'`` (numba where it is installed). None takes
            ``$UAV_WORLD_KERNEL`` where it is set (which every node of a mission inherits,
            so the graph and an in-process run agree), else the config's ``world.kernel``
            (``'numpy'`` by default).
        :param threads: threads that share a compiled step's blocks of worlds (from two
            full blocks, ``2 * world_kernel.BLOCK`` worlds, on): the same bits with any
            count. None takes ``$UAV_WORLD_THREADS``, else 2 where two CPUs are usable.
        """
        if not isinstance(num_worlds, int) or isinstance(num_worlds, bool) or num_worlds < 1:
            raise ValueError(f'num_worlds must be an integer >= 1, got {num_worlds!r}')
        self.kernel = choose_kernel(kernel, getattr(config, 'kernel', 'numpy'),
                                    compiled=not getattr(config, 'obs_relayed', False))
        self.threads = choose_threads(threads)
        self.config = config
        self.num_worlds = num_worlds
        c = config
        k = self.constants = WorldConstants.from_config(config)  # worked out once
        self.layout = k.layout
        self.num_uavs, self.num_pairs = c.num_uavs, c.num_pairs
        self.num_power_levels = len(k.power_levels)
        self.num_actions = c.num_actions
        self.obs_dim, self.state_dim = k.layout.obs_dim, k.layout.state_dim
        self.moves, self.power_levels, self.jammers = k.moves, k.power_levels, k.jammers
        self.reward_weights = {name: float(getattr(c, name)) for name in WEIGHT_NAMES}
        if self.kernel == 'numba':
            self.backend = KernelBackend(k, num_worlds, self.threads)
            self.threads = self.backend.threads
        else:
            self.backend = NumpyBackend(k, num_worlds)
        self.arrays = None
        """The WorldState (after ``reset``)."""
        self._seen = None  # the Reset at the current positions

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
        self.arrays = WorldState(self.constants, seed, ids)
        self.arrays.start_episodes(np.ones(self.num_worlds, dtype=bool))
        self._seen = self.backend.observe(self.arrays)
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
        self.arrays.episode[which] += np.uint64(1)
        self.arrays.start_episodes(which)
        self._seen = self.backend.observe(self.arrays)
        return self.current()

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
            sum is R_t (``world_step.step_result`` builds it).
        :raises ValueError: for actions of the wrong shape, dtype or range (the world is
            left unchanged).
        """
        self._require_reset()
        actions = self._check_actions(actions)
        self.arrays.step_count = self.arrays.step_count + 1
        result, self._seen = self.backend.step(self.arrays, actions, self._seen.action_mask,
                                               self.reward_weights)
        return result

    def _check_actions(self, actions):
        """Return ``actions`` as C-contiguous int64, or raise a ValueError naming the fault."""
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
        if self.backend.first_outside(checked, self.num_actions):
            bad = (actions < 0) | (actions >= self.num_actions)
            world, uav = np.argwhere(bad)[0]
            raise ValueError(f'action {actions[world, uav]} of UAV {uav} in world {world} is '
                             f'outside [0, {self.num_actions})')
        return checked

    # ------------------------------------------------------------- observing
    def current(self):
        """Return the current observations, state and action masks (copies)."""
        self._require_reset()
        return Reset(*(array.copy() for array in self._seen))

    def jammer_distance(self):
        """Return each UAV's distance to its nearest jammer ``(B, N_U)`` in m."""
        self._require_reset()
        return self.backend.jammer_distance()

    def snapshot(self):
        """Return positions and resources as batch-first arrays (for WorldState, plots)."""
        self._require_reset()
        a = self.arrays
        users = a.users.transpose(2, 1, 0)
        return {
            'episode_step': a.step_count.copy(),
            'uav_positions': a.pos.transpose(2, 1, 0).copy(),
            'uav_energy': a.energy.T.copy(), 'uav_tau_stay': a.tau_stay.T.copy(),
            'uav_tx_power': a.tx_power.T.copy(),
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
        c, a, p = self.config, self.arrays, self.num_pairs
        checked = {}
        for name, value, count in (('uav_positions', uav_positions, self.num_uavs),
                                   ('source_positions', source_positions, p),
                                   ('destination_positions', destination_positions, p)):
            if value is not None:
                checked[name] = self._check_positions(name, value, count).transpose(2, 1, 0)
        if 'uav_positions' in checked:
            a.pos[...] = checked['uav_positions']
        for name, users in (('source_positions', slice(0, p)),
                            ('destination_positions', slice(p, 2 * p))):
            if name in checked:
                a.users[:2, users] = checked[name][:2]
                a.users[2, users] = c.user_height_m
                a.waypoints[:, users] = checked[name][:2]
        self._seen = self.backend.observe(a)
        return self.current()

    def _check_positions(self, name, value, count):
        """Return ``value`` as ``(B, count, 3)`` floats inside the area (and the band)."""
        c = self.config
        value = np.asarray(value, dtype=float)
        if value.shape != (self.num_worlds, count, 3):
            raise ValueError(f'{name} must have shape {(self.num_worlds, count, 3)}, '
                             f'got {value.shape}')
        if not np.isfinite(value).all():
            raise ValueError(f'{name} contains NaN or infinity')
        xy = value[..., :2]
        if (xy < 0).any() or (xy > c.area_size_m).any():
            raise ValueError(f'{name} puts a node outside the {c.area_size_m} m area')
        if name == 'uav_positions' and ((value[..., 2] < c.altitude_min_m).any()
                                        or (value[..., 2] > c.altitude_max_m).any()):
            raise ValueError(f'{name} puts a UAV outside the altitude band '
                             f'[{c.altitude_min_m}, {c.altitude_max_m}] m')
        return value

    # ------------------------------------------------------------- saving
    def state_dict(self):
        """Return everything that determines the worlds' future, as arrays and plain values."""
        self._require_reset()
        state = {name: getattr(self.arrays, name).copy() for name in WorldState.ARRAYS}
        state.update(seed=self.arrays.seed, reward_weights=dict(self.reward_weights))
        return state

    def load_state_dict(self, state):
        """
        Restore what ``state_dict`` returned (for a world of the same config and size).

        :raises ValueError: if an array is missing or of another shape.
        """
        if self.arrays is None:
            self.reset(int(state['seed']))
        for key in WorldState.ARRAYS:
            current = getattr(self.arrays, key)
            if key == 'convoy_offset' and key not in state and not self.constants.convoy:
                continue  # a state saved before convoy mobility existed: all zero then
            value = np.asarray(state[key]) if key in state else None
            if value is None or value.shape != current.shape:
                raise ValueError(f'world state {key}: expected shape {current.shape}, got '
                                 f'{None if value is None else value.shape}')
            current[...] = value  # in place: position, energy and tau_stay are views
        self.arrays.seed = int(state['seed'])
        self.set_reward_weights(state['reward_weights'])
        self._seen = self.backend.observe(self.arrays)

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
        if self.arrays is None:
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


def choose_kernel(kernel, configured='numpy', compiled=True):
    """
    Resolve ``RelayWorld``'s kernel argument to ``'numba'`` or ``'numpy'``.

    :param kernel: the argument; None takes ``$UAV_WORLD_KERNEL`` where it is set, else
        ``configured``.
    :param configured: the world's ``world.kernel``.
    :param compiled: False for a world the compiled kernel does not compute
        (``world.obs_relayed``): ``'auto'`` is then numpy.
    :raises ValueError: for an unknown kernel (naming ``$UAV_WORLD_KERNEL`` if it came from
        there), or ``'numba'`` without numba installed or for a world it does not compute.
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
    if not compiled:
        if kernel == 'numba':
            raise ValueError(f'{source} is numba, but the compiled world has no '
                             'world.obs_relayed: use numpy or auto')
        return 'numpy'
    if importlib.util.find_spec('numba') is None:  # found, not imported: that takes ~0.7 s
        if kernel == 'numba':
            raise ValueError(f'{source} is numba, but numba is not installed')
        return 'numpy'
    return 'numba'
