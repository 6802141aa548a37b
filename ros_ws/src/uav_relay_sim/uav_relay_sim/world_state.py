"""
The state of B relay worlds: the arrays that determine their future, and episode starts.

The arrays are batch-last (``(3, N, B)`` positions, ``(N, B)`` energies), so that numpy's
inner loops and the compiled kernel's innermost loops run over the worlds. Both backends
(``world_numpy``, ``world_backend.KernelBackend``) read and update the same ``WorldState``
in place; an episode starts the same way for both (``start_episodes``), from the
counter-based draws of ``uav_relay_sim.counter_rng``: world b's episodes depend only on
(seed, world id, episode).
"""

import math

import numpy as np
from uav_relay_sim.counter_rng import derive_keys, uniform

INIT_STREAM = 0
"""counter_rng's stream of an episode's initial positions and waypoints."""


class WorldState:
    """Positions, energies, waypoints and counters of B worlds (batch-last arrays)."""

    ARRAYS = ('world_ids', 'episode', 'keys', 'uav', 'users', 'waypoints', 'tx_power',
              'step_count', 'convoy_offset')
    """The arrays that ``RelayWorld.state_dict`` saves, in its order."""

    def __init__(self, constants, seed, world_ids):
        """
        Allocate the state of ``len(world_ids)`` worlds (all zero until ``start_episodes``).

        :param constants: the worlds' ``world_constants.WorldConstants``.
        :param seed: integer seed of the run (>= 0).
        :param world_ids: ``(B,)`` integer identities of the worlds.
        """
        c = self.config = constants.config
        self.constants = constants
        self.seed = int(seed)
        b, n, users = len(world_ids), c.num_uavs, 2 * c.num_pairs
        self.world_ids = np.asarray(world_ids).astype(np.uint64)
        self.episode = np.zeros(b, dtype=np.uint64)
        self.keys = np.zeros(b, dtype=np.uint64)
        # Position, energy and tau_stay of each UAV in one (5, N, B) array, the first five
        # entries of its observation, so that they go into it in one copy; all updates are
        # in place.
        self.uav = np.zeros((5, n, b))
        self.users = np.zeros((3, users, b))
        self.waypoints = np.zeros((2, users, b))
        self.tx_power = np.zeros((n, b))
        self.convoy_offset = np.zeros((2, c.num_pairs, b))  # D_n - S_n (convoy mobility)
        self.step_count = np.zeros(b, dtype=np.int64)

    @property
    def pos(self):
        """``(3, N, B)`` the UAV positions, in m (a view of ``uav``)."""
        return self.uav[:3]

    @property
    def energy(self):
        """``(N, B)`` the UAV battery energies, in J (a view of ``uav``)."""
        return self.uav[3]

    @property
    def tau_stay(self):
        """``(N, B)`` the UAVs' consecutive steps in place (a view of ``uav``)."""
        return self.uav[4]

    def start_episodes(self, which):
        """Draw a new episode's positions, waypoints and headings where ``which`` is True."""
        c = self.config
        idx = np.flatnonzero(which)
        if not idx.size:
            return
        keys = derive_keys(self.seed, self.world_ids[idx], self.episode[idx])
        self.keys[idx] = keys
        n, users, g = c.num_uavs, 2 * c.num_pairs, c.grid_cells()
        draw = uniform(keys, INIT_STREAM, (g * g + 3 * n + 4 * users,)).T  # (D, b)
        cells = np.argsort(draw[:g * g], axis=0)[:n]  # (n, b): a random cell per UAV
        u = draw[g * g:g * g + 3 * n].reshape(3, n, -1)
        cell_size = c.area_size_m / g
        margin = c.collision_distance_m
        free = cell_size - 2 * margin
        pos = self.pos
        pos[0][:, idx] = (cells % g) * cell_size + margin + free * u[0]
        pos[1][:, idx] = (cells // g) * cell_size + margin + free * u[1]
        pos[2][:, idx] = c.altitude_min_m + (c.altitude_max_m - c.altitude_min_m) * u[2]
        rest = draw[g * g + 3 * n:].reshape(4, users, -1) * c.area_size_m
        self.users[0][:, idx] = rest[0]
        self.users[1][:, idx] = rest[1]
        self.users[2][:, idx] = c.user_height_m
        self.waypoints[:, :, idx] = rest[2:]
        if self.constants.convoy:  # a heading per pair from D_n's own draw (its x slot)
            heading = 2 * math.pi * rest[0, c.num_pairs:] / c.area_size_m
            self.convoy_offset[:, :, idx] = c.convoy_spacing_m * np.stack(
                (np.cos(heading), np.sin(heading)))
            self.follow_sources()
        self.energy[:, idx] = c.battery_capacity_j
        self.tau_stay[:, idx] = 0.0
        self.tx_power[:, idx] = 0.0
        self.step_count[idx] = 0

    def follow_sources(self):
        """Convoy mobility: put each D_n at its offset from S_n, clipped to the area."""
        p = self.config.num_pairs
        np.clip(self.users[:2, :p] + self.convoy_offset, 0.0, self.config.area_size_m,
                out=self.users[:2, p:])
