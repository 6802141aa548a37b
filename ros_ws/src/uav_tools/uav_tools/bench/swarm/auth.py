"""
Part 5 (``--only auth``): the cost of the authenticated control plane (``uav_common.auth``).

B = 1 execute missions with and without the mission key, alternated (ABBA); the ratio of
the medians with a per-side bootstrap interval and the median of the pair ratios with an
interval over the pairs; the simulator's CPU per tick either way; the weight-push latency
either way; and, in this process, what tagging and checking each control-plane message
costs.
"""

import hmac
import secrets
import statistics

import numpy as np
from rclpy.serialization import serialize_message
from uav_agent.actor import architecture_name
from uav_agent.policy_weights import weights_message
from uav_common.auth import MissionKey, sign_serialized
from uav_common.swarm_messages import action_bytes, action_message, transition_message
from uav_msgs.msg import Action, PolicyWeights, Transition
from uav_relay_sim.world import RelayWorld
from uav_tools.bench.swarm.missions import (graph_mission, load_policy, NO_KEY, report_part,
                                            steps_for, weight_push)
from uav_tools.harness import ab_order, median_ratio_ci, paired_ratio_ci, per_call_ms


def control_messages(actors, world_config):
    """Return one agent's PolicyWeights, one Action and one Transition at B = 1."""
    wc = world_config
    weights = weights_message(0, 2, architecture_name(actors.hidden), actors.obs_dim,
                              actors.num_actions,
                              {k: v.numpy() for k, v in actors.agent_tensors(0).items()})
    world = RelayWorld(wc, 1)
    before = world.reset(0)
    step = world.step(np.zeros((1, wc.num_uavs), np.int64))
    transition = transition_message(0, {
        'state': before.state, 'observations': before.observations,
        'actions': step.info['applied_actions'], 'global_reward': step.global_reward,
        'individual_rewards': step.individual_rewards,
        'global_terms': step.info['global_terms'],
        'individual_terms': step.info['individual_terms'], 'next_state': step.state,
        'next_observations': step.observations, 'next_action_mask': step.action_mask,
        'terminated': step.terminated, 'truncated': step.truncated,
        'policy_versions': np.zeros(wc.num_uavs, np.uint64)}, 0.0)
    action = action_message(0, 0, np.zeros(1), 2, 0.0, 'ctde', 0.0)
    return weights, action, transition


def action_tag_ms(key, action):
    """
    Return what an agent's tagged Action costs, written each way and tagged each way.

    An agent's action as it is sent (CDR from numpy, tagged) against the message built and
    serialized by rclpy first; the tag against the one-shot HMAC and against a copy of an
    hmac.HMAC that had taken the key and the prefix (the tags of earlier revisions); the
    tag and the copy again with the caches flushed before each call (a 32 MB array summed):
    an agent tags one action a tick, after six other processes have had the two cores.
    """
    chosen = np.zeros(1, np.int64)
    result = {'action_message_sign_ms': per_call_ms(
        lambda: key.sign(action_message(0, 0, chosen, 2, 0.0, 'ctde', 0.0)), 2000)}
    result['action_bytes_sign_ms'] = per_call_ms(
        lambda: sign_serialized(key, action_bytes(0, 0, chosen, 2, 0.0, 'ctde', 0.0), Action),
        2000)
    signed, prefix = key.sign(action), key._prefix + b'uav_msgs/msg/Action\0'
    result['action_tag_ms'] = per_call_ms(lambda: key.tag('uav_msgs/msg/Action', signed), 2000)
    result['action_one_shot_tag_ms'] = per_call_ms(
        lambda: hmac.digest(key._secret, b''.join((prefix, signed[:4], signed[36:])),
                            'sha256'), 2000)
    base = hmac.new(key._secret, prefix, 'sha256')

    def hmac_copy_tag():
        mac = base.copy()
        mac.update(signed[:4])
        mac.update(signed[36:])
        return mac.digest()
    assert hmac_copy_tag() == key.tag('uav_msgs/msg/Action', signed)
    result['action_hmac_copy_tag_ms'] = per_call_ms(hmac_copy_tag, 2000)
    flush = np.ones(4 << 20).sum
    result['action_tag_cold_ms'] = per_call_ms(
        lambda: key.tag('uav_msgs/msg/Action', signed), 300, before=flush)
    result['action_hmac_copy_tag_cold_ms'] = per_call_ms(hmac_copy_tag, 300, before=flush)
    return result


def tagging_ms(actors, world_config):
    """Return the in-process cost (ms) of tagging and checking each control-plane message."""
    key = MissionKey(secrets.token_bytes(32), 'bench')
    weights, action, transition = control_messages(actors, world_config)
    result = {}
    for name, message, msg_type in (('weights', weights, PolicyWeights),
                                    ('action', action, Action),
                                    ('transition', transition, Transition)):
        signed = key.sign(message)
        result[f'{name}_bytes'] = len(signed)
        result[f'{name}_serialize_ms'] = per_call_ms(lambda m=message: serialize_message(m), 200)
        result[f'{name}_sign_ms'] = per_call_ms(lambda m=message: key.sign(m), 200)
        result[f'{name}_check_ms'] = per_call_ms(lambda s=signed, t=msg_type: key.check(s, t),
                                                 200)
    result.update(action_tag_ms(key, action))
    # A push: the trainer tags N agents' weights, each agent checks its own.
    result['push_ms'] = (world_config.num_uavs * (result['weights_sign_ms']
                                                  - result['weights_serialize_ms'])
                         + result['weights_check_ms'])
    return result


def auth_cost(root, checkpoint, actors, world_config, pairs, quick):
    """Measure B = 1 missions and weight pushes with and without the key, side by side."""
    steps = steps_for(1, quick)
    runs = {'with': [], 'without': []}
    sim_cpu = {'with': [], 'without': []}  # the simulator's CPU ms per tick (median)
    for pair in range(pairs):
        # ABBA: the order flips every pair, so that neither side always runs first.
        for label, extra in ab_order(pair, (('with', ()), ('without', NO_KEY))):
            mission = graph_mission(root, checkpoint, 1, steps, extra,
                                    name=f'auth_{label}_{pair}')
            runs[label].append(mission['ticks_per_s'])
            phases = mission['tick_phases_ms'] or {}  # None: a mission too short to time
            if 'tick' in phases:
                sim_cpu[label].append(phases['tick']['cpu_ms_p50'])
            print(f'auth: B=1 {label} key, run {pair + 1}/{pairs}: '
                  f'{mission["ticks_per_s"]:,.0f} ticks/s', flush=True)
    pushes = {}
    for label, extra in (('with', ()), ('without', NO_KEY)):
        latencies, _ = weight_push(root, quick, extra, name=f'auth_weights_{label}')
        pushes[label] = statistics.median(latencies) if latencies else None
    with_key, without = statistics.median(runs['with']), statistics.median(runs['without'])
    tagging = tagging_ms(actors, world_config)
    pair_median, pair_ci = paired_ratio_ci(runs['with'], runs['without'])
    return {'b1_ticks_per_s_with_key': runs['with'], 'b1_ticks_per_s_without_key':
            runs['without'], 'b1_tick_rate_ratio': with_key / without,
            'b1_pair_ratios': [a / b for a, b in zip(runs['with'], runs['without'])],
            'b1_tick_rate_ratio_ci95': median_ratio_ci(runs['with'], runs['without']),
            'b1_pair_ratio_median': pair_median, 'b1_pair_ratio_ci95': pair_ci,
            'push_latency_ms_with_key': pushes['with'],
            'push_latency_ms_without_key': pushes['without'], 'tagging': tagging,
            'b1_sim_cpu_ms_per_tick_with_key': sim_cpu['with'],
            'b1_sim_cpu_ms_per_tick_without_key': sim_cpu['without'],
            'b1_sim_cpu_ratio': (statistics.median(sim_cpu['with'])
                                 / statistics.median(sim_cpu['without'])
                                 if sim_cpu['with'] and sim_cpu['without'] else None),
            'b1_sim_cpu_ratio_ci95': median_ratio_ci(sim_cpu['with'], sim_cpu['without']),
            'steps': steps, 'pairs': pairs}


def auth_targets(auth):
    """Return the authentication targets: <= 5 % of the B = 1 tick rate, <= 2 ms a push."""
    ratio, push = auth['b1_tick_rate_ratio'], auth['tagging']['push_ms']
    return {
        'auth_b1_tick_rate': {'target': 'B=1 tick rate with the key >= 0.95x without',
                              'value': ratio, 'met': bool(ratio >= 0.95)},
        'auth_push_ms': {'target': 'tagging + checking a weight push <= 2 ms',
                         'value': push, 'met': bool(push <= 2.0)},
    }


def auth_lines(auth):
    """Return the printed lines of the authentication measurement."""
    tagging = auth['tagging']
    lines = [f'auth: B=1 ticks/s with the key {auth["b1_ticks_per_s_with_key"]}, without '
             f'{auth["b1_ticks_per_s_without_key"]}: median ratio '
             f'{auth["b1_tick_rate_ratio"]:.3f}']
    if auth.get('b1_tick_rate_ratio_ci95'):
        low, high = auth['b1_tick_rate_ratio_ci95']
        lines.append(f'auth: 95 % bootstrap interval of the ratio {low:.3f}-{high:.3f}; per '
                     'pair ' + ', '.join(f'{r:.3f}' for r in auth['b1_pair_ratios']))
    if auth.get('b1_pair_ratio_ci95'):
        low, high = auth['b1_pair_ratio_ci95']
        lines.append(f'auth: median of the {len(auth["b1_pair_ratios"])} pair ratios '
                     f'{auth["b1_pair_ratio_median"]:.3f} (95 % bootstrap interval over the '
                     f'pairs {low:.3f}-{high:.3f}): 0.95 '
                     + ('is below the interval: the <= 5 % cost is shown beyond the noise'
                        if low >= 0.95 else 'is inside the interval: not shown beyond the '
                        'noise'))
    if auth.get('b1_sim_cpu_ratio'):
        low, high = auth['b1_sim_cpu_ratio_ci95'] or (float('nan'), float('nan'))
        per_tick = ', '.join(f'{v:.3f}' for v in auth['b1_sim_cpu_ms_per_tick_with_key'])
        lines.append("auth: the simulator's CPU per tick (median ms of each mission) with the "
                     f'key {per_tick}, without '
                     + ', '.join(f'{v:.3f}' for v in auth['b1_sim_cpu_ms_per_tick_without_key'])
                     + f': ratio of the medians '
                     f'{auth["b1_sim_cpu_ratio"]:.3f} (95 % interval {low:.3f}-{high:.3f})')
    if auth['push_latency_ms_with_key'] and auth['push_latency_ms_without_key']:
        lines.append(f'auth: weight push latency median {auth["push_latency_ms_with_key"]:.1f}'
                     f' ms with the key, {auth["push_latency_ms_without_key"]:.1f} ms without')
    for name in ('weights', 'action', 'transition'):
        lines.append(f'auth: {name} ({tagging[name + "_bytes"]} B): serialize '
                     f'{tagging[name + "_serialize_ms"]:.3f} ms, serialize + tag '
                     f'{tagging[name + "_sign_ms"]:.3f} ms, check '
                     f'{tagging[name + "_check_ms"]:.3f} ms')
    lines.append(f'auth: one push (tag {auth["tagging"]["push_ms"]:.3f} ms of work: N agents\' '
                 'tags + one check)')
    if 'action_bytes_sign_ms' in tagging:
        lines.append(f'auth: an agent\'s tagged action: {tagging["action_bytes_sign_ms"]:.4f} ms '
                     f'written from numpy, {tagging["action_message_sign_ms"]:.4f} ms as an '
                     f'rclpy message; its tag {tagging["action_tag_ms"]:.4f} ms, one-shot HMAC '
                     f'{tagging["action_one_shot_tag_ms"]:.4f} ms'
                     + (f', a copy of an hmac.HMAC {tagging["action_hmac_copy_tag_ms"]:.4f} ms'
                        if 'action_hmac_copy_tag_ms' in tagging else ''))
    if 'action_tag_cold_ms' in tagging:
        lines.append(f'auth: with the caches flushed before each call: the tag '
                     f'{tagging["action_tag_cold_ms"]:.4f} ms, a copy of an hmac.HMAC '
                     f'{tagging["action_hmac_copy_tag_cold_ms"]:.4f} ms')
    return lines


def report_auth(args, auth):
    """Print and write the authentication part alone (``--only auth``)."""
    return report_part(args, 'auth', auth, auth_targets(auth), auth_lines(auth))


def run(args, root):
    """``--only auth``: part 5 alone."""
    actors, _, world_config = load_policy(args.checkpoint)
    return report_auth(args, auth_cost(root, args.checkpoint, actors, world_config,
                                       args.auth_pairs, args.quick))
