"""
The world's parameters: the paper's values as defaults, and every choice it leaves open.

Fields marked *paper* are fixed by the paper (its Section II and Table I); all others are
choices the paper leaves open, each with its rationale. Values live
in ``config/world.yaml`` under ``world:``; load them with ``load_world_config``.
"""

import dataclasses
import math

from uav_common.params import build_config, check, load_params
from uav_common.world_layout import observation_layout

MOVE_NAMES = ('stay', 'north', 'south', 'east', 'west', 'up', 'down')
WORLD_KERNELS = ('auto', 'numba', 'numpy')
"""The values of ``world.kernel``. 'numpy' is the reference (``uav_relay_sim.world``), which
every committed result used; 'numba' the compiled step (``uav_relay_sim.world_kernel``: the
same trajectories, rewards equal to 1e-12); 'auto' numba where it is installed (faster at
every B: 66 against 764 us a step at B = 1, 195 against 1,130 at 16). ``$UAV_WORLD_KERNEL``,
when set, overrides it. The kernel is not part of the world's identity (equality, resume)."""
OBS_MODES = ('paper', 'extended', 'pairs')
"""The values of ``world.obs_mode`` (see ``WorldConfig.obs_dim``)."""


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    """Geometry, radio, mobility, energy, safety and reward shaping of the relay world."""

    area_size_m: float = 120.0
    """*paper*: side of the square ground area, in m; x and y lie in [0, area_size_m]."""
    altitude_min_m: float = 15.0
    """*paper*: lowest UAV altitude, in m."""
    altitude_max_m: float = 35.0
    """*paper*: highest UAV altitude, in m."""
    num_uavs: int = 5
    """*paper*: number of UAV relays N_U."""
    num_pairs: int = 5
    """*paper*: number of ground user pairs N_C (a source S_n and a destination D_n each)."""
    jammer_positions_m: tuple[float, ...] = (2.0, 2.0, 1.5, 8.0, 8.0, 1.5)
    """*paper*: static jammer positions, flattened (x, y, z) per jammer, in m."""
    jammer_power_w: float = 0.5
    """*paper*: transmit power of every jammer (always on), in W."""
    path_loss_exponent: float = 2.0
    """*paper*: alpha in G = d^-alpha (deterministic path loss, no fading)."""
    bandwidth_hz: float = 1.23e6
    """*paper*: bandwidth W of the relay band, in Hz."""
    power_levels_w: tuple[float, ...] = (0.05, 0.12, 0.25)
    """*paper*: the UAV transmit power levels, in W (3 levels x 7 moves = 21 actions)."""

    noise_power_w: float = 4.0e-14
    """sigma^2, in W: kTB at 290 K over 1.23 MHz (-113 dBm) plus a 9 dB receiver noise figure."""
    user_tx_power_w: float = 0.1
    """Uplink power of every source user, in W: a handheld/vehicle radio below the UAVs' max."""
    user_height_m: float = 1.5
    """Antenna height of ground users, in m: the jammers' height, a vehicle-mounted antenna."""
    min_link_distance_m: float = 1.0
    """Distances below this count as this in the path loss, in m: keeps d^-alpha finite."""
    max_pairs_per_uav: int = 5
    """Most pairs one UAV relays at once; it shares W equally among them (FDMA)."""

    move_step_m: float = 4.0
    """Horizontal distance of one N/S/E/W move, in m: about 4 m/s at 1 s per step."""
    climb_step_m: float = 2.0
    """Vertical distance of one up/down move, in m: multirotor climb rates are below cruise."""
    step_duration_s: float = 1.0
    """Simulated time of one step, in s (sets energy per step and /clock)."""
    user_speed_m_per_step: float = 1.0
    """GCV speed, in m per step, moving by random waypoint (uniform waypoints in the area)."""
    user_mobility: str = 'independent'
    """'independent' (each user its own random waypoint) or 'convoy' (D_n moves with S_n)."""
    convoy_spacing_m: float = 30.0
    """Convoy mobility: D_n keeps this distance from S_n, in m (a heading drawn per episode)."""
    episode_length: int = 100
    """Steps per episode; an episode that reaches it is truncated (bootstrapping is valid)."""

    battery_capacity_j: float = 20000.0
    """UAV battery energy at reset, in J: enough for one episode of continuous climbing."""
    hover_power_w: float = 100.0
    """Power drawn when hovering, in W (every step costs at least this times the step)."""
    move_power_w: float = 40.0
    """Extra power of a horizontal move, in W."""
    climb_power_w: float = 80.0
    """Extra power of a climb, in W (a descent costs only hover power)."""

    collision_distance_m: float = 5.0
    """Two UAVs closer than this, in m, have collided; the safety mask never lets that happen."""
    risk_distance_m: float = 15.0
    """UAV pairs closer than this, in m, pay a collision-risk penalty rising to 1 at contact."""
    safety_mask: bool = True
    """Apply the safety mask to every policy's actions (the paper's setting); off for study."""

    obs_num_users: int = 4
    """K: ground users (sources and destinations) in each UAV's local observation."""
    obs_order: str = 'distance'
    """Order of the K users in o_i: 'distance' (nearest first) or 'index' (S_1..S_C, D_1..D_C)."""
    obs_mode: str = 'paper'
    """o_i: 'paper' (own state, K users), 'extended' (+ users' roles, partners, M UAVs) or
    'pairs' (every pair, nearest midpoint first, + M UAVs; K and obs_order unused)."""
    obs_num_uavs: int = 2
    """M: other UAVs (nearest first) whose relative positions the 'extended'/'pairs' o_i holds."""
    obs_relayed: bool = False
    """'pairs' o_i only: also one flag per pair slot, 1 where the UAV itself relays the pair."""
    obs_pair_order: str = 'distance'
    """'pairs' o_i only: its pair slots nearest midpoint first ('distance') or in pair order
    ('index': slot n is always pair n, so an actor can tell the pairs apart)."""
    credit: str = 'relay'
    """R_i of r_i: 'relay' (what UAV i relays; paper) or 'marginal' (team - team without i)."""
    ideal_spacing_m: float = 30.0
    """Inter-UAV distance at which the spacing part of R_coop saturates, in m."""

    w_thr: float = 1.0
    """Weight of total throughput (per Mbit/s) in the global reward R_t (initial value)."""
    w_coop: float = 0.5
    """Weight of the cooperation bonus R_coop in R_t (initial value)."""
    w_col: float = 2.0
    """Weight of the collision-risk penalty P_col in R_t (initial value, curriculum-driven)."""
    w_fly: float = 0.1
    """Weight of the flight-energy penalty P_fly in R_t (initial value)."""
    alpha_thr: float = 1.0
    """Weight of the UAV's own relayed throughput (per Mbit/s) in its individual reward r_i."""
    alpha_assign: float = 0.2
    """Weight of the assignment bonus B_assign in r_i."""
    alpha_col: float = 1.0
    """Weight of the shared collision-risk penalty in r_i."""

    kernel: str = dataclasses.field(default='numpy', compare=False)
    """How a step is computed: 'numpy' (the reference), 'numba' (compiled) or 'auto'."""

    def __post_init__(self):
        """Check ranges; a bad value is a ConfigError naming the field."""
        positive = ('area_size_m', 'jammer_power_w', 'path_loss_exponent', 'bandwidth_hz',
                    'noise_power_w', 'user_tx_power_w', 'min_link_distance_m', 'move_step_m',
                    'climb_step_m', 'step_duration_s', 'battery_capacity_j',
                    'collision_distance_m', 'ideal_spacing_m')
        for key in positive:
            check(getattr(self, key) > 0, key, f'must be > 0, got {getattr(self, key)}')
        non_negative = ('user_height_m', 'user_speed_m_per_step', 'hover_power_w',
                        'move_power_w', 'climb_power_w', 'w_thr', 'w_coop', 'w_col', 'w_fly',
                        'alpha_thr', 'alpha_assign', 'alpha_col')
        for key in non_negative:
            check(getattr(self, key) >= 0, key, f'must be >= 0, got {getattr(self, key)}')
        check(0 <= self.altitude_min_m, 'altitude_min_m', 'must be >= 0')
        check(self.altitude_min_m < self.altitude_max_m, 'altitude_max_m',
              f'altitude range upside down: {self.altitude_min_m} .. {self.altitude_max_m}')
        for key in ('num_uavs', 'num_pairs', 'episode_length', 'obs_num_users',
                    'max_pairs_per_uav'):
            check(getattr(self, key) >= 1, key, f'must be >= 1, got {getattr(self, key)}')
        check(self.num_uavs <= 64, 'num_uavs', 'at most 64 UAVs')
        check(self.obs_mode == 'pairs' or self.obs_num_users <= 2 * self.num_pairs,
              'obs_num_users',
              f'K = {self.obs_num_users} exceeds the {2 * self.num_pairs} ground users')
        check(len(self.power_levels_w) >= 1 and all(p > 0 for p in self.power_levels_w),
              'power_levels_w', 'needs at least one level, all > 0')
        check(list(self.power_levels_w) == sorted(self.power_levels_w), 'power_levels_w',
              'levels must be in increasing order')
        check(len(self.jammer_positions_m) % 3 == 0, 'jammer_positions_m',
              f'needs (x, y, z) per jammer, got {len(self.jammer_positions_m)} numbers')
        for j, (x, y, z) in enumerate(self.jammers()):
            check(0 <= x <= self.area_size_m and 0 <= y <= self.area_size_m and z >= 0,
                  'jammer_positions_m', f'jammer {j} at ({x}, {y}, {z}) is outside the area')
        check(self.user_height_m < self.altitude_min_m, 'user_height_m',
              'ground users must be below the lowest UAV altitude')
        check(self.obs_order in ('distance', 'index'), 'obs_order',
              f"must be 'distance' or 'index', got {self.obs_order!r}")
        check(self.kernel in WORLD_KERNELS, 'kernel',
              f'must be one of {", ".join(WORLD_KERNELS)}, got {self.kernel!r}')
        check(self.obs_mode in OBS_MODES, 'obs_mode',
              f'must be one of {", ".join(OBS_MODES)}, got {self.obs_mode!r}')
        check(self.obs_num_uavs >= 0, 'obs_num_uavs', f'must be >= 0, got {self.obs_num_uavs}')
        check(not self.obs_relayed or self.obs_mode == 'pairs', 'obs_relayed',
              f"needs obs_mode 'pairs', got {self.obs_mode!r}")
        check(self.obs_pair_order in ('distance', 'index'), 'obs_pair_order',
              f"must be 'distance' or 'index', got {self.obs_pair_order!r}")
        check(self.obs_pair_order == 'distance' or self.obs_mode == 'pairs', 'obs_pair_order',
              f"'index' needs obs_mode 'pairs', got {self.obs_mode!r}")
        check(self.user_mobility in ('independent', 'convoy'), 'user_mobility',
              f"must be 'independent' or 'convoy', got {self.user_mobility!r}")
        check(0 <= self.convoy_spacing_m <= self.area_size_m, 'convoy_spacing_m',
              f'must be in [0, area_size_m], got {self.convoy_spacing_m}')
        check(self.credit in ('relay', 'marginal'), 'credit',
              f"must be 'relay' or 'marginal', got {self.credit!r}")
        check(self.risk_distance_m > self.collision_distance_m, 'risk_distance_m',
              'must be larger than collision_distance_m')
        cell = self.area_size_m / self.grid_cells()
        check(cell > 2 * self.collision_distance_m, 'collision_distance_m',
              f'too large to start {self.num_uavs} UAVs apart in a {self.area_size_m} m area')

    # Derived quantities, used by the world and documented here once.
    @property
    def num_jammers(self):
        """Return the number of jammers J."""
        return len(self.jammer_positions_m) // 3

    def jammers(self):
        """Return jammer positions as a list of (x, y, z) tuples, in m."""
        p = self.jammer_positions_m
        return [tuple(p[i:i + 3]) for i in range(0, len(p), 3)]

    @property
    def num_actions(self):
        """7 moves x the power levels."""
        return len(MOVE_NAMES) * len(self.power_levels_w)

    @property
    def obs_uavs(self):
        """Other UAVs in the extended or pairs o_i: M, at most N_U - 1 (0 for the paper's)."""
        return min(self.obs_num_uavs, self.num_uavs - 1) if self.obs_mode != 'paper' else 0

    @property
    def layout(self):
        """
        Return where each number of o_i and s sits (``uav_common.world_layout``).

        o_i: own x, y, z, energy, tau_stay; then dx, dy, dz, gain_db per observed user. The
        'extended' o_i appends, per observed user, its role (+1 source, -1 destination) and
        its partner's dx, dy, dz; then dx, dy, dz of the M nearest other UAVs. The 'pairs'
        o_i has, after the own five, one entry of PAIR_FEATURES per ground pair (every pair,
        the nearest midpoint first; no per-user part), with ``obs_relayed`` one flag per
        pair slot (1: this UAV relays that pair at these positions), then the M UAVs.
        """
        return observation_layout(self.obs_mode, self.num_uavs, self.num_pairs,
                                  self.obs_num_users, self.obs_uavs, self.obs_relayed)

    @property
    def obs_dim(self):
        """Return the length of o_i (``layout``)."""
        return self.layout.obs_dim

    @property
    def state_dim(self):
        """UAV x, y, z, energy, tau_stay for every UAV; x, y, z of every ground user."""
        return self.layout.state_dim

    def grid_cells(self):
        """Return the side of the start grid: UAVs start one per cell of it."""
        return math.ceil(math.sqrt(self.num_uavs))


def load_world_config(path=None, node_name=None, overrides=None):
    """
    Return the WorldConfig of a parameter file's ``world:`` section (defaults without one).

    :param path: a ROS 2 parameter YAML file, or None for the defaults.
    :param node_name: merge this node's block over ``/**``.
    :param overrides: mapping of field values applied last (e.g. from a command line).
    """
    values = load_params(path, node_name).get('world', {}) if path else {}
    if overrides and isinstance(values, dict):
        values = {**values, **overrides}
    return build_config(WorldConfig, values, 'world')
