"""What a world returns: a Reset (what a policy needs to act), a Step and its info."""

from typing import NamedTuple

import numpy as np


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


class Radio(NamedTuple):
    """The association and the rates of a step, batch-first."""

    uplink: np.ndarray
    """``(B, N_C)`` uplink rates, in bit/s (0 where unserved)."""
    downlink: np.ndarray
    """``(B, N_C)`` downlink rates, in bit/s."""
    pair_rate: np.ndarray
    """``(B, N_C)`` two-hop rates, in bit/s."""
    throughput: np.ndarray
    """``(B,)`` the team's throughput, in Mbit/s."""
    uav_throughput: np.ndarray
    """``(B, N_U)`` what each UAV relays, in Mbit/s."""
    assignment: np.ndarray
    """``(B, N_C)`` each pair's relay (UAV index, -1 when unserved)."""
    load: np.ndarray
    """``(B, N_U)`` pairs per UAV."""


def step_result(seen, rewards, done, radio, terms, motion, weighted):
    """
    Return the Step both backends give: its fields and its info, built here only.

    :param seen: the Reset at s_{t+1}: ``(observations, state, action_mask)``.
    :param rewards: ``(global_reward (B,), individual_rewards (B, N))``.
    :param done: ``(terminated, truncated)`` ``(B,)`` bools.
    :param radio: a Radio.
    :param terms: ``(collision, collision_penalty, flight_penalty, cooperation,
        global_terms (B, 4), individual_terms (B, N, 3))``.
    :param motion: ``(jammer_distance_m, energy_j, applied_actions, masked)`` ``(B, N)``.
    :param weighted: the four weighted global terms ``(B,)`` each (their sum is R_t).
    """
    collision, collision_penalty, flight_penalty, cooperation, global_terms, \
        individual_terms = terms
    jammer_distance, energy, applied, masked = motion
    info = {
        'uplink_rate_bps': radio.uplink, 'downlink_rate_bps': radio.downlink,
        'pair_rate_bps': radio.pair_rate, 'throughput_mbps': radio.throughput,
        'uav_throughput_mbps': radio.uav_throughput, 'assignment': radio.assignment,
        'pairs_per_uav': radio.load, 'collision': collision,
        'collision_penalty': collision_penalty, 'flight_penalty': flight_penalty,
        'cooperation': cooperation, 'jammer_distance_m': jammer_distance,
        'energy_j': energy, 'applied_actions': applied, 'masked': masked,
        'reward_throughput': weighted[0], 'reward_cooperation': weighted[1],
        'reward_collision': weighted[2], 'reward_flight': weighted[3],
        'global_terms': global_terms, 'individual_terms': individual_terms,
    }
    return Step(*seen, *rewards, *done, info)
