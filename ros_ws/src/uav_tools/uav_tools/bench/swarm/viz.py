"""
Part 6 (``--only viz``): the cost of ``/viz/markers``.

B = 1 execute missions with nobody subscribed and with a subscriber (a separate process
taking the serialized markers, as a Foxglove/RViz bridge forwards them), alternated on one
reserved domain; and, in this process, what a tick costs the simulator either way: building
one MarkerArray, and the subscription-count check that is all a tick does when nobody
subscribes.
"""

import os
import signal
import statistics
import subprocess
import sys
import time

import domain_coordinator
import numpy as np
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from uav_relay_sim.viz_markers import markers_message
from uav_relay_sim.world import RelayWorld
from uav_tools.bench.swarm.missions import graph_mission, load_policy, report_part, steps_for
from uav_tools.harness import ab_order, per_call_ms
from visualization_msgs.msg import MarkerArray


VIZ_SUBSCRIBER = """
import sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from visualization_msgs.msg import MarkerArray
from uav_common import graph
rclpy.init()
node = rclpy.create_node('viz_viewer')
count = [0, 0]
def take(data):
    count[0] += 1
    count[1] += len(data)
node.create_subscription(MarkerArray, '/viz/markers', take,
                         graph.qos_profile('viz/markers', 'reader'), raw=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print(count[0], count[1], flush=True)
"""


def viewed_missions(root, checkpoint, pairs, steps):
    """
    Fly B = 1 missions without and with a subscriber, alternated, on one reserved domain.

    :returns: ``({'with': ticks/s, 'without': ticks/s}, [[messages, bytes] per viewer])``.
    """
    runs, received = {'with': [], 'without': []}, []
    with domain_coordinator.domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        for pair in range(pairs):
            for label in ab_order(pair, ('without', 'with')):
                viewer = None
                if label == 'with':
                    viewer = subprocess.Popen([sys.executable, '-c', VIZ_SUBSCRIBER], env=env,
                                              stdout=subprocess.PIPE, text=True)
                    time.sleep(3.0)  # its imports and discovery, before the mission starts
                try:
                    mission = graph_mission(root, checkpoint, 1, steps,
                                            ('--domain-id', str(domain)),
                                            name=f'viz_{label}_{pair}')
                finally:
                    if viewer is not None:
                        viewer.send_signal(signal.SIGINT)
                        out, _ = viewer.communicate(timeout=30)
                        received.append([int(v) for v in out.split()[:2]] or [0, 0])
                runs[label].append(mission['ticks_per_s'])
                print(f'viz: B=1 {label} a subscriber, run {pair + 1}/{pairs}: '
                      f'{mission["ticks_per_s"]:,.0f} ticks/s', flush=True)
    return runs, received


def markers_ms(world_config):
    """Return (ms to build one MarkerArray as CDR, ms for rclpy only to serialize it)."""
    world = RelayWorld(world_config, 1)
    world.reset(0)
    step = world.step(np.zeros((1, world_config.num_uavs), dtype=np.int64))
    snapshot = world.snapshot()
    build_ms = per_call_ms(lambda: markers_message(snapshot, 0, world_config, 1.0, step.info),
                           300)
    message = deserialize_message(markers_message(snapshot, 0, world_config, 1.0, step.info),
                                  MarkerArray)
    return build_ms, per_call_ms(lambda: serialize_message(message), 100)


def viz_cost(root, checkpoint, world_config, pairs, quick):
    """Measure B = 1 missions with and without a /viz/markers subscriber, side by side."""
    steps = steps_for(1, quick)
    runs, received = viewed_missions(root, checkpoint, pairs, steps)
    build_ms, rclpy_ms = markers_ms(world_config)
    count_us = subscription_count_us()
    with_sub, without = statistics.median(runs['with']), statistics.median(runs['without'])
    return {'b1_ticks_per_s_with_subscriber': runs['with'],
            'b1_ticks_per_s_without_subscriber': runs['without'],
            'b1_tick_rate_ratio': with_sub / without,
            'messages_received': [r[0] for r in received],
            'bytes_per_message': (received[0][1] / max(received[0][0], 1)) if received else None,
            'build_ms': build_ms, 'rclpy_serialize_ms': rclpy_ms,
            'idle_check_us': count_us, 'idle_check_share_of_tick':
                count_us * 1e-6 * without, 'steps': steps, 'pairs': pairs}


def subscription_count_us(repeats=2000):
    """Return the cost of one ``Publisher.get_subscription_count`` (the idle check), in us."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=0)
    try:
        node = rclpy.create_node('viz_idle_check', context=context)
        publisher = node.create_publisher(MarkerArray, '/bench/viz_idle_check', 10)
        start = time.perf_counter()
        for _ in range(repeats):
            publisher.get_subscription_count()
        seconds = time.perf_counter() - start
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return seconds / repeats * 1e6


def viz_targets(viz):
    """Return the markers target: <= 10 % of the B = 1 tick rate with a subscriber."""
    ratio = viz['b1_tick_rate_ratio']
    return {'viz_b1_tick_rate': {'target': 'B=1 tick rate with a /viz/markers subscriber '
                                           '>= 0.90x without', 'value': ratio,
                                 'met': ratio >= 0.90}}


def viz_lines(viz):
    """Return the printed lines of the markers measurement."""
    return [f'viz: B=1 ticks/s with a /viz/markers subscriber '
            f'{[round(v) for v in viz["b1_ticks_per_s_with_subscriber"]]}, without '
            f'{[round(v) for v in viz["b1_ticks_per_s_without_subscriber"]]}: median ratio '
            f'{viz["b1_tick_rate_ratio"]:.3f} (messages received per mission: '
            f'{viz["messages_received"]})',
            f'viz: one MarkerArray {viz["build_ms"]:.3f} ms to build as CDR here '
            f'(rclpy would take {viz["rclpy_serialize_ms"]:.3f} ms only to serialize it); '
            f'nobody subscribed: {viz["idle_check_us"]:.1f} us a tick '
            f'({100 * viz["idle_check_share_of_tick"]:.2f} % of a B = 1 tick)']


def report_viz(args, viz):
    """Print and write the markers part alone (``--only viz``)."""
    return report_part(args, 'viz', viz, viz_targets(viz), viz_lines(viz))


def run(args, root):
    """``--only viz``: part 6 alone."""
    world_config = load_policy(args.checkpoint)[2]
    return report_viz(args, viz_cost(root, args.checkpoint, world_config, args.viz_pairs,
                                     args.quick))
