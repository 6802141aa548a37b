"""
The reward terms and their weights: the one formula of R_t and r_i.

The world reports its rewards as unweighted terms (``info['global_terms']``,
``info['individual_terms']``, carried by ``uav_msgs/Transition``); the world, the replay
and the curriculum weight them here, so a change of weights never leaves stale rewards.
"""

WEIGHT_NAMES = ('w_thr', 'w_coop', 'w_col', 'w_fly', 'alpha_thr', 'alpha_assign', 'alpha_col')
"""The reward weights of ``world:`` that the curriculum may move, in this order."""

GLOBAL_TERMS = ('throughput_mbps', 'cooperation', 'collision_penalty', 'flight_penalty')
"""The unweighted terms of R_t, in the order of ``info['global_terms']``."""
INDIVIDUAL_TERMS = ('credit_throughput_mbps', 'assign_bonus', 'collision_penalty')
"""The unweighted terms of r_i, in the order of ``info['individual_terms']``."""


def weighted_rewards(global_terms, individual_terms, weights):
    """
    Weight the reward terms: the one formula of R_t and r_i, for the world and the replay.

    R_t = w_thr thr + w_coop R_coop - w_col P_col - w_fly P_fly and
    r_i = alpha_thr R_i + alpha_assign B_assign(i) - alpha_col P_col.

    :param global_terms: ``(..., 4)`` in the order of GLOBAL_TERMS.
    :param individual_terms: ``(..., N, 3)`` in the order of INDIVIDUAL_TERMS.
    :param weights: mapping with every name of ``WEIGHT_NAMES``.
    :return: ``(R (...), r (..., N))``.
    """
    w = weights
    g, i = global_terms, individual_terms
    global_reward = (w['w_thr'] * g[..., 0] + w['w_coop'] * g[..., 1]
                     - w['w_col'] * g[..., 2] - w['w_fly'] * g[..., 3])
    individual = (w['alpha_thr'] * i[..., 0] + w['alpha_assign'] * i[..., 1]
                  - w['alpha_col'] * i[..., 2])
    return global_reward, individual
