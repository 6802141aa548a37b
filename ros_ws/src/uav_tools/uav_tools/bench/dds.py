"""
Measure what one observation -> action exchange costs through Fast DDS, beside in-process.

    uav_bench dds [--sizes 1 256] [--rounds 2000] [--json OUT.json]

(the committed run: ``--json docs/runs/bench/dds/exchange.json``).

The lock-step tick sends, per UAV, one Observation (simulator -> agent) and one Action
(agent -> simulator). This measures that exchange alone, without the world or a forward
pass, so that what the graph adds to a tick can be read apart from the work it carries:

- **through the graph**: this process (the simulator's side) publishes an Observation of B
  worlds built as the simulator builds it (``swarm_messages.observation_bytes``) on the
  graph's QoS; an echo process (the agent's side: rclpy's EventsExecutor, the agent's
  decoding and checks, an Action written and tagged as an agent does) answers with an
  Action of B worlds, which this side checks and reads as the simulator does. A round is
  one such exchange, the next starting when the answer is read; ``--gap-ms`` waits between
  rounds (a tick's world step and bookkeeping, during which other processes run);
- **in-process**: the same bytes built, decoded, tagged and checked in one process, one
  round after another with the same gap; its parts are timed apart (building the
  Observation; the agent's decoding, checks and tagged Action; the simulator's check and
  reading of it).

For each B it prints the round's wall time (median and p99) and the CPU of both sides per
round (each process's ``process_time``: Fast DDS's threads included), against the
in-process CPU per round. The two are measured alternately, ``--repeats`` times each, on an
isolated ROS domain. A tick of N UAVs makes N such exchanges (overlapping where the cores
allow).
"""

import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import time

import numpy as np
from uav_common import cdr
from uav_common.auth import MissionKey, open_message, sign_serialized
from uav_common.swarm_messages import (action_bytes, observation_bytes, read_action,
                                       read_observation)
from uav_msgs.msg import Action, Observation
from uav_tools.harness import ab_order, REPO, write_json

TOPICS = ('/bench_dds/observation', '/bench_dds/action')
ANSWER_TIMEOUT_S = 10.0


def encoded(size, obs_dim, num_actions):
    """Return the arrays of one agent's Observation of ``size`` worlds."""
    rng = np.random.default_rng(size)
    observations = rng.standard_normal((size, obs_dim)).astype(np.float32)
    mask = np.ones((size, num_actions), dtype=bool)
    return observations, mask, np.zeros(size, dtype=bool)


class Sides:
    """The simulator's and the agent's handling of one exchange, as the nodes do it."""

    def __init__(self, obs_dim, num_actions, secret):
        self.obs_dim, self.num_actions = obs_dim, num_actions
        self.key = MissionKey(secret, 'bench_dds')

    def observation(self, tick, arrays):
        """Return the bytes of one Observation, as the simulator builds them."""
        observations, mask, start = arrays
        return observation_bytes(tick, 0, observations, mask, start, tick * 0.1)

    def answer(self, serialized):
        """Decode and check an Observation and return a tagged Action, as an agent does."""
        message = cdr.decode(serialized, Observation)
        observations, mask = read_observation(message, 0, self.obs_dim, self.num_actions)
        actions = np.argmax(mask, axis=1)  # no forward pass: the exchange alone
        return sign_serialized(self.key, action_bytes(
            message.tick, 0, actions, 1, 0.0, 'bench', 0.0), Action)

    def take(self, serialized, size):
        """Check an Action's tag and read it, as the simulator does; return its tick."""
        message = open_message(self.key, serialized, Action)
        read_action(message, size, self.num_actions)
        return message.tick


def inprocess(sides, size, rounds, gap_s):
    """Return the CPU ms per round of the exchange's work in one process, and of its parts."""
    arrays = encoded(size, sides.obs_dim, sides.num_actions)
    parts = {'observation': [], 'answer': [], 'take': []}
    for tick in range(rounds):
        begin = time.process_time()
        observation = sides.observation(tick, arrays)
        built = time.process_time()
        answer = sides.answer(observation)
        answered = time.process_time()
        sides.take(answer, size)
        parts['observation'].append(built - begin)
        parts['answer'].append(answered - built)
        parts['take'].append(time.process_time() - answered)
        if gap_s:
            time.sleep(gap_s)
    total = [sum(values) for values in zip(*parts.values())]
    return (1e3 * statistics.median(total[rounds // 10:]),
            {name: 1e3 * statistics.median(values[rounds // 10:])
             for name, values in parts.items()})


def echo(args):
    """Run the agent's side until SIGINT; print the CPU seconds it used per answer."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from uav_common import graph
    from uav_common.node_lifecycle import spin_until_stopped, stop_node
    sides = Sides(args.obs_dim, args.num_actions, bytes.fromhex(os.environ['BENCH_DDS_KEY']))
    rclpy.init()
    node = rclpy.create_node('bench_dds_echo')
    writer = node.create_publisher(Action, TOPICS[1], graph.qos_profile('action', 'writer'))
    answered = [0, 0.0]

    def on_observation(serialized):
        if answered[0] == 0:
            answered[1] = time.process_time()  # CPU from the first answer on
        writer.publish(sides.answer(serialized))
        answered[0] += 1

    node.create_subscription(Observation, TOPICS[0], on_observation,
                             graph.qos_profile('observation', 'reader'), raw=True)
    executor = EventsExecutor()
    executor.add_node(node)
    spin_until_stopped(node, executor)  # until the parent's SIGINT
    stop_node(node, executor)
    cpu = time.process_time() - answered[1]
    print(json.dumps({'answers': answered[0], 'cpu_s': cpu}), flush=True)
    return 0


def exchange(sides, size, rounds, gap_s, graph_side):
    """
    Make ``rounds`` exchanges with the echo; return each one's (wall s, CPU s), an array.

    :param graph_side: ``(writer, answers, executor, peer)``: the Observation writer, the
        list the Action reader appends to, the executor spinning it, the echo process.
    """
    writer, answers, executor, peer = graph_side
    arrays = encoded(size, sides.obs_dim, sides.num_actions)
    times = []
    for tick in range(rounds):
        begin, cpu = time.perf_counter(), time.process_time()
        writer.publish(sides.observation(tick, arrays))
        waited = time.monotonic() + ANSWER_TIMEOUT_S
        while not answers:
            executor.spin_once(timeout_sec=1.0)
            if not answers and (peer.poll() is not None or time.monotonic() > waited):
                raise RuntimeError(f'no answer to round {tick} from the echo '
                                   f'process (exit code {peer.poll()})')
        if sides.take(answers.pop(), size) != tick:
            raise RuntimeError(f'an answer out of order at round {tick}')
        times.append((time.perf_counter() - begin, time.process_time() - cpu))
        if gap_s:
            time.sleep(gap_s)
    return np.array(times).reshape(-1, 2)


def through_graph(sides, size, rounds, gap_s, env):
    """Return (wall ms per round: median, p99; CPU ms per round: this side, the echo)."""
    import signal

    import rclpy
    from rclpy.experimental import EventsExecutor
    from uav_common import graph
    peer = subprocess.Popen([sys.executable, '-m', 'uav_tools.bench.dds', '--echo',
                             '--obs-dim', str(sides.obs_dim),
                             '--num-actions', str(sides.num_actions)],
                            env=env, stdout=subprocess.PIPE, text=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('bench_dds_sim', context=context)
        writer = node.create_publisher(Observation, TOPICS[0],
                                       graph.qos_profile('observation', 'writer'))
        answers = []
        node.create_subscription(Action, TOPICS[1], answers.append,
                                 graph.qos_profile('action', 'reader'), raw=True)
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 30
        while not (writer.get_subscription_count() and node.count_publishers(TOPICS[1])):
            if time.monotonic() > deadline or peer.poll() is not None:
                raise RuntimeError('the echo process did not join the graph')
            executor.spin_once(timeout_sec=0.05)
        warmup = rounds // 10
        walls, cpus = exchange(sides, size, warmup + rounds, gap_s,
                               (writer, answers, executor, peer))[warmup:].T
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        peer.send_signal(signal.SIGINT)
        try:
            out, _ = peer.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            peer.kill()
            raise RuntimeError('the echo process did not stop on SIGINT') from None
    reported = json.loads(out.strip().splitlines()[-1])
    if peer.returncode != 0 or reported['answers'] != warmup + rounds:
        raise RuntimeError(f'the echo process exited {peer.returncode} after '
                           f'{reported["answers"]} answers of {warmup + rounds}')
    walls = sorted(walls.tolist())
    return (1e3 * statistics.median(walls), 1e3 * walls[int(0.99 * (len(walls) - 1))],
            1e3 * statistics.median(cpus.tolist()), 1e3 * reported['cpu_s'] / reported['answers'])


def main(argv=None):
    """Measure each B alternately through the graph and in-process; print and save."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[1, 256])
    parser.add_argument('--rounds', type=int, default=2000)
    parser.add_argument('--repeats', type=int, default=2,
                        help='runs of each side per B, alternated')
    parser.add_argument('--gap-ms', type=float, default=1.0)
    parser.add_argument('--checkpoint', type=Path, default=REPO / 'models' / 'ctde_default.pt',
                        help='the policy whose observation and action sizes are sent')
    parser.add_argument('--json', type=Path)
    parser.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--obs-dim', type=int, help=argparse.SUPPRESS)
    parser.add_argument('--num-actions', type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.echo:
        return echo(args)
    if args.rounds < 10 or args.repeats < 1 or args.gap_ms < 0 or min(args.sizes) < 1:
        parser.error('--rounds >= 10, --repeats >= 1, --gap-ms >= 0 and sizes >= 1')
    from uav_agent.policy_format import read_policy
    try:
        meta = read_policy(args.checkpoint)[0]
    except (OSError, ValueError) as error:
        parser.error(f'--checkpoint {args.checkpoint}: {error}')
    key = os.urandom(32)  # the echo's copy goes through its environment (BENCH_DDS_KEY)
    sides = Sides(meta['obs_dim'], meta['num_actions'], key)
    try:
        results = measure(args, sides, key)
    except RuntimeError as error:
        print(f'uav_bench dds: error: {error}', file=sys.stderr)
        return 1
    report(args, results)
    return 0


def measure(args, sides, key):
    """Return the results of every B (through the graph and in-process, alternated)."""
    import domain_coordinator
    gap_s = args.gap_ms / 1e3
    results = {}
    with domain_coordinator.domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', BENCH_DDS_KEY=key.hex())
        os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        for size in args.sizes:
            runs = {'graph': [], 'inprocess_cpu_ms': [], 'inprocess_parts_ms': []}
            for repeat in range(args.repeats):
                for side in ab_order(repeat, ('graph', 'inprocess')):
                    if side == 'graph':
                        runs['graph'].append(through_graph(sides, size, args.rounds, gap_s, env))
                        wall, p99, cpu, peer = runs['graph'][-1]
                        print(f'uav_bench dds: B={size} graph, run {repeat + 1}/{args.repeats}: '
                              f'round {wall:.3f} ms (p99 {p99:.3f}), CPU {cpu:.3f} + '
                              f'{peer:.3f} ms', flush=True)
                    else:
                        total, parts = inprocess(sides, size, args.rounds, gap_s)
                        runs['inprocess_cpu_ms'].append(total)
                        runs['inprocess_parts_ms'].append(parts)
                        print(f'uav_bench dds: B={size} in-process, run {repeat + 1}/'
                              f'{args.repeats}: CPU {total:.3f} ms (' + ', '.join(
                                  f'{name} {ms:.3f}' for name, ms in parts.items()) + ')',
                              flush=True)
            graph_runs = np.array(runs['graph'])
            wall, p99, cpu, peer = np.median(graph_runs, axis=0)
            local = statistics.median(runs['inprocess_cpu_ms'])
            results[str(size)] = {
                'bytes': {'observation': len(sides.observation(0, encoded(
                    size, sides.obs_dim, sides.num_actions)))},
                'round_ms_p50': wall, 'round_ms_p99': p99, 'cpu_ms_sim_side': cpu,
                'cpu_ms_agent_side': peer, 'inprocess_cpu_ms': local,
                'inprocess_parts_ms': {name: statistics.median(
                    run[name] for run in runs['inprocess_parts_ms'])
                    for name in runs['inprocess_parts_ms'][0]},
                'graph_cpu_over_inprocess': (cpu + peer) / local, 'runs': runs}
    return results


def report(args, results):
    """Print the table; write the JSON if asked."""
    print(f'\n{"B":>4} {"obs bytes":>10} {"round p50 ms":>13} {"p99 ms":>8} '
          f'{"CPU sim side":>13} {"CPU agent side":>15} {"in-process CPU":>15} {"ratio":>7}')
    for size, r in results.items():
        print(f'{size:>4} {r["bytes"]["observation"]:>10,} {r["round_ms_p50"]:>13.3f} '
              f'{r["round_ms_p99"]:>8.3f} {r["cpu_ms_sim_side"]:>13.3f} '
              f'{r["cpu_ms_agent_side"]:>15.3f} {r["inprocess_cpu_ms"]:>15.3f} '
              f'{r["graph_cpu_over_inprocess"]:>6.1f}x')
    write_json(args.json, {'rounds': args.rounds, 'gap_ms': args.gap_ms,
                           'repeats': args.repeats, 'sizes': results})


if __name__ == '__main__':
    sys.exit(main())
