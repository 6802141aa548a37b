"""
Where each number of o_i and s sits: the one layout the world, its kernel and readers share.

o_i starts with the UAV's own ``OWN_FEATURES``. The 'paper' and 'extended' o_i then hold,
per observed user (the K nearest, ``obs_num_users``), its ``USER_FEATURES``; the
'extended' one next, per observed user again, its ``EXTENDED_USER_FEATURES``. The 'pairs'
o_i holds instead one entry of ``PAIR_FEATURES`` per ground pair (nearest midpoint first).
With ``world.obs_relayed`` the 'pairs' o_i next holds one flag per pair slot (1.0 where the
UAV itself relays that slot's pair). The 'extended' and 'pairs' o_i end with the
``UAV_FEATURES`` of the M nearest other UAVs.
s holds every UAV's position, then every energy, every tau_stay, then every ground
user's position (sources, then destinations).
"""

import dataclasses
import functools

OWN_FEATURES = ('x', 'y', 'z', 'energy_j', 'tau_stay')
"""The UAV's own position (m), battery energy (J) and tau_stay: the first entries of o_i."""
USER_FEATURES = ('dx', 'dy', 'dz', 'gain_db')
"""One observed user: offsets (m) from the UAV and the link's gain (dB)."""
EXTENDED_USER_FEATURES = ('role', 'partner_dx', 'partner_dy', 'partner_dz')
"""One observed user in the extended o_i: +1 source or -1 destination, its partner's offsets."""
PAIR_FEATURES = ('mid_dx', 'mid_dy', 'mid_dz', 'mid_horizontal_m', 'src_dx', 'src_dy',
                 'src_dz', 'dst_dx', 'dst_dy', 'dst_dz', 'src_gain_db', 'dst_gain_db')
"""One ground pair in the 'pairs' o_i: offsets (m) from the UAV to the pair's midpoint, its
horizontal distance, the offsets to S_n and D_n, and the gains of both links (dB)."""
UAV_FEATURES = ('dx', 'dy', 'dz')
"""One of the M nearest other UAVs: its offsets (m)."""


@dataclasses.dataclass(frozen=True)
class ObservationLayout:
    """
    The offsets of every block of o_i ``(obs_dim,)`` and s ``(state_dim,)``.

    o_i: the UAV's own ``OWN_FEATURES`` are entries ``[0, own)``; the K observed users'
    (``users``; 0 in the 'pairs' o_i) ``USER_FEATURES`` start at ``user_at`` (user k's at
    ``user_at + 4 k``), their ``EXTENDED_USER_FEATURES`` (the 'extended' o_i only) at
    ``extended_at``; the ``pairs`` ground pairs' ``PAIR_FEATURES`` (the 'pairs' o_i only,
    else 0 pairs) at ``pair_at`` (slot j's at ``pair_at + 12 j``); the ``relayed`` flags of
    those slots (``obs_relayed`` only, else 0) at ``relayed_at``; the M nearest other UAVs'
    (``uavs``; 0 in the paper's o_i) ``UAV_FEATURES`` at ``uav_at``, the last ``3 M``
    entries of the ``obs_dim``.

    s: the ``num_uavs`` positions first, their energies from ``energy_at`` (``3 N_U``),
    tau_stay from ``tau_stay_at``, the 2 N_C ground users' positions from ``users_at``, of
    ``state_dim`` in all.
    """

    own: int
    users: int
    user_at: int
    extended_at: int
    pairs: int
    pair_at: int
    relayed: int
    relayed_at: int
    uavs: int
    uav_at: int
    obs_dim: int
    num_uavs: int
    energy_at: int
    tau_stay_at: int
    users_at: int
    state_dim: int

    def users_block(self, obs):
        """Return the view ``(..., K, USER_FEATURES)`` of the observed users in ``obs``."""
        return _block(obs, self.user_at, self.users, len(USER_FEATURES))

    def extended_block(self, obs):
        """Return the view ``(..., K, EXTENDED_USER_FEATURES)`` of the extended o_i."""
        width = len(EXTENDED_USER_FEATURES)
        extended = (self.relayed_at - self.extended_at - PAIR_WIDTH * self.pairs) // width
        return _block(obs, self.extended_at, extended, width)

    def pairs_block(self, obs):
        """Return the view ``(..., pairs, PAIR_FEATURES)`` of the 'pairs' o_i."""
        return _block(obs, self.pair_at, self.pairs, PAIR_WIDTH)

    def relayed_block(self, obs):
        """Return the view ``(..., relayed)`` of the relayed flags (one per pair slot)."""
        return obs[..., self.relayed_at:self.relayed_at + self.relayed]

    def uavs_block(self, obs):
        """Return the view ``(..., M, UAV_FEATURES)`` of the M nearest UAVs in ``obs``."""
        return _block(obs, self.uav_at, self.uavs, len(UAV_FEATURES))


PAIR_WIDTH = len(PAIR_FEATURES)


def _block(obs, at, count, width):
    """Return ``obs[..., at:at + count * width]`` as a ``(..., count, width)`` view."""
    return obs[..., at:at + count * width].reshape(obs.shape[:-1] + (count, width))


@functools.lru_cache(maxsize=64)
def observation_layout(obs_mode, num_uavs, num_pairs, obs_num_users, obs_uavs,
                       obs_relayed=False):
    """
    Return the ObservationLayout of a world (``WorldConfig.layout`` calls this).

    :param obs_mode: ``'paper'``, ``'extended'`` or ``'pairs'``.
    :param obs_uavs: M, the other UAVs observed (``WorldConfig.obs_uavs``).
    :param obs_relayed: the 'pairs' o_i's relayed flags (``WorldConfig.obs_relayed``).
    """
    own = len(OWN_FEATURES)
    pairs = num_pairs if obs_mode == 'pairs' else 0
    users = 0 if obs_mode == 'pairs' else obs_num_users
    extended_at = own + len(USER_FEATURES) * users
    extended = len(EXTENDED_USER_FEATURES) * users if obs_mode == 'extended' else 0
    relayed_at = extended_at + extended + len(PAIR_FEATURES) * pairs
    relayed = pairs if obs_relayed else 0
    uav_at = relayed_at + relayed
    return ObservationLayout(
        own=own, users=users, user_at=own, extended_at=extended_at, pairs=pairs, pair_at=own,
        relayed=relayed, relayed_at=relayed_at, uavs=obs_uavs, uav_at=uav_at,
        obs_dim=uav_at + len(UAV_FEATURES) * obs_uavs,
        num_uavs=num_uavs, energy_at=3 * num_uavs, tau_stay_at=4 * num_uavs,
        users_at=5 * num_uavs, state_dim=5 * num_uavs + 6 * num_pairs)
