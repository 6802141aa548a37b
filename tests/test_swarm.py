"""
The swarm through the real ROS 2 graph: launcher, simulator, agents, trainer as processes.

Each test starts ``uav_swarm`` (the launcher behind ``scripts/run_swarm.sh``) or single
nodes on a domain reserved for it, with localhost-only discovery, and stops them after.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time

from helpers import (alive, assert_no_segment_left, children_of, LAUNCH_TIMEOUT_S, node_logs,
                     node_pid, POLICY, REPO_ROOT, ros_environment, swarm, thread_policies,
                     wait_for_line)
import numpy as np
import pytest
import torch
from uav_agent.baselines import make_baseline
from uav_common.world_config import WorldConfig
from uav_relay_sim.episode_metrics import METRIC_KEYS
from uav_relay_sim.evaluation import evaluate
from uav_trainer.policy_file import load_actors


def assert_same_metrics(summary, reference):
    """Every SPEC metric (mean and CI) of the mission equals the in-process evaluation's."""
    for key in METRIC_KEYS:
        assert summary[key] == reference[key], key


def test_default_mission_flies_the_policy_beside_safe_greedy(ros_domain, tmp_path):
    """No mode (the README's first command): 16 worlds of ctde_default, then of safe_greedy."""
    result = swarm('--steps', 5, domain_id=ros_domain, run_dir=tmp_path / 'run')
    assert result.returncode == 0, result.stderr + node_logs(tmp_path / 'run')
    comparison = json.loads((tmp_path / 'run' / 'comparison.json').read_text())
    assert [row['policy'] for row in comparison] == ['ctde', 'safe_greedy']
    for name in ('ctde', 'safe_greedy'):
        summary = json.loads((tmp_path / 'run' / name / 'summary.json').read_text())
        assert summary['num_worlds'] == 16, name
        assert summary['ticks'] == 5, name
        # Every node left cleanly when stopped (the sim by itself), none by a signal; but one
        # whose DDS teardown hung (rclpy / Fast DDS, node_lifecycle.TEARDOWN_LIMIT_S) ends
        # itself with 1, named by the launcher, its segment then removed by the launcher.
        nodes = ('sim', 'monitor', *(f'agent_{i}' for i in range(5)))
        hung = summary['teardown_hung']
        assert summary['exits'] == {n: int(n in hung) for n in nodes}, (
            summary['exits'], node_logs(tmp_path / 'run' / name))
        # Every other node destroyed its own shared-memory segment on its way out.
        record = assert_no_segment_left(tmp_path / 'run' / name, killed=hung)
        assert {e['node'] for e in record['segments']} == set(nodes), record
        # Both missions' figures (the first one's drawn while the second flew) are there.
        for figure in ('trajectories.png', 'throughput.png', 'mission.gif'):
            assert (tmp_path / 'run' / name / figure).stat().st_size > 1000, (name, figure)


def test_baseline_mission_equals_in_process_evaluation(ros_domain, tmp_path):
    """`baseline safe_greedy` through the graph = uav_evaluate --policy safe_greedy, exactly."""
    result = swarm('baseline', 'safe_greedy', '--worlds', 3, '--steps', 100, '--seed', 4,
                   domain_id=ros_domain, run_dir=tmp_path / 'run')
    assert result.returncode == 0, result.stderr + node_logs(tmp_path / 'run')
    assert result.stdout.strip().splitlines()[-1] == f'run folder: {tmp_path / "run"}'
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    world = WorldConfig()
    _, reference = evaluate(make_baseline('safe_greedy', world, seed=4), world, 3, 4,
                            num_worlds=3)
    assert (summary['episodes'], summary['fallbacks']) == (3, 0), node_logs(tmp_path / 'run')
    assert summary['policy'] == 'safe_greedy'
    assert_same_metrics(summary, reference)
    for name in ('config.yaml', 'metrics.csv', 'mission.npz', 'trajectories.png',
                 'throughput.png', 'logs/sim.log', 'logs/agent_4.log'):
        assert (tmp_path / 'run' / name).is_file(), name


def test_a_scenario_flies_through_the_graph_as_in_process(ros_domain, tmp_path):
    """`--scenario crowded`: its world in every node, the in-process metrics, a GIF of it."""
    from PIL import Image
    from uav_common.registry import resolve_sections
    result = swarm('baseline', 'safe_greedy', '--scenario', 'crowded', '--worlds', 2,
                   '--steps', 100, '--seed', 4, domain_id=ros_domain, run_dir=tmp_path / 'run')
    assert result.returncode == 0, result.stderr + node_logs(tmp_path / 'run')
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    sections = resolve_sections([], scenario='crowded')
    world = sections['world']
    _, reference = evaluate(make_baseline('safe_greedy', world, sections['baselines'], seed=4),
                            world, 2, 4, num_worlds=2)
    assert_same_metrics(summary, reference)
    mission = np.load(tmp_path / 'run' / 'mission.npz')
    assert mission['source_positions'].shape == (100, 8, 3)
    with Image.open(tmp_path / 'run' / 'mission.gif') as image:
        assert image.n_frames == 100


def test_a_checkpoint_flies_a_scenario_in_its_own_observation():
    """The trained world is the layer under the scenario: its o_i stays, the world changes."""
    from uav_bringup.mission import mission_sections
    from uav_bringup.uav_swarm import parse_args
    args = parse_args(['execute', '--scenario', 'one_pair_per_uav', '--checkpoint',
                       str(POLICY)])
    world = mission_sections(args, 'execute', POLICY)['world']
    _, trained = load_actors(POLICY)
    assert world.max_pairs_per_uav == 1
    assert world.obs_mode == trained['obs_mode']
    assert world.obs_num_users == trained['obs_num_users']
    args = parse_args(['execute', '--scenario', 'large', '--checkpoint', str(POLICY)])
    with pytest.raises(ValueError, match=r'does not fit this world \(UAVs: 5 in the model, 10 '):
        mission_sections(args, 'execute', POLICY)


def test_a_scenario_model_flies_in_its_own_pair_order():
    """The one_pair_per_uav model keeps its pair-ordered o_i; a named scenario is the world."""
    from uav_bringup.mission import mission_sections
    from uav_bringup.uav_swarm import parse_args
    model = REPO_ROOT / 'models' / 'one_pair_per_uav.pt'
    paper = WorldConfig().max_pairs_per_uav
    for scenario, max_pairs in (('one_pair_per_uav', 1), ('paper', paper), (None, 1)):
        named = [] if scenario is None else ['--scenario', scenario]
        args = parse_args(['execute', *named, '--checkpoint', str(model)])
        world = mission_sections(args, 'execute', model)['world']
        assert (world.obs_pair_order, world.max_pairs_per_uav) == ('index', max_pairs)
    default = mission_sections(parse_args(['execute', '--checkpoint', str(POLICY)]), 'execute',
                               POLICY)['world']
    assert default.obs_pair_order == 'distance'


def test_a_checkpoint_older_than_the_published_policy_flies_exported(tmp_path):
    """A v2 training checkpoint carries no policy agents read: the launcher exports one."""
    from uav_agent.policy_format import load_agent_actor
    from uav_bringup.mission import agents_checkpoint, mission_sections
    from uav_bringup.uav_swarm import parse_args
    released = torch.load(POLICY, weights_only=True)
    old = tmp_path / 'latest.pt'  # the layout of a v2 checkpoint's actors and world
    torch.save({'format': 'uav-relay-marl/ctde-checkpoint-v2',
                'actors_meta': {k: released[k] for k in ('num_agents', 'obs_dim',
                                                         'num_actions', 'hidden')},
                'learner': {'actors': released['actors']},
                'configs': {'world': released['world']}}, old)
    args = parse_args(['execute', '--checkpoint', str(old)])
    assert mission_sections(args, 'execute', old)['world'] == mission_sections(
        parse_args(['execute', '--checkpoint', str(POLICY)]), 'execute', POLICY)['world']
    assert agents_checkpoint(POLICY, tmp_path) == POLICY  # a policy file flies as it is
    flown = agents_checkpoint(old, tmp_path)
    assert flown == tmp_path / 'flown_policy.pt'
    obs = np.random.default_rng(1).normal(size=(32, released['obs_dim'])).astype(np.float32)
    assert np.array_equal(load_agent_actor(flown, 3)[0].q_values(obs),
                          load_agent_actor(POLICY, 3)[0].q_values(obs))


def test_execute_from_checkpoint_equals_uav_evaluate(ros_domain, tmp_path):
    """`execute --checkpoint` = `uav_evaluate --checkpoint` on the same seeds, exactly."""
    result = swarm('execute', '--checkpoint', POLICY, '--worlds', 4, '--steps', 100,
                   '--seed', 2, domain_id=ros_domain, run_dir=tmp_path / 'run')
    assert result.returncode == 0, result.stderr + node_logs(tmp_path / 'run')
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    evaluated = tmp_path / 'evaluate.json'
    subprocess.run([sys.executable, '-m', 'uav_bringup.uav_evaluate', '--checkpoint', POLICY,
                    '--episodes', '4', '--worlds', '4', '--seed', '2', '--json', evaluated],
                   check=True, capture_output=True, cwd=REPO_ROOT)
    reference = json.loads(evaluated.read_text())
    assert (summary['episodes'], summary['fallbacks']) == (4, 0), node_logs(tmp_path / 'run')
    assert summary['policy_versions'] == [0] * 5  # flown from the file, no trainer
    assert_same_metrics(summary, reference)
    # Where the ticks went: every phase timed, and the phases make up the whole tick.
    phases = summary['tick_phases_ms']
    assert set(phases) == {'actions', 'world', 'observations', 'bookkeeping', 'tick'}
    assert all(value['wall_ms_p50'] > 0 for value in phases.values()), phases
    assert 0.8 < phases['tick']['wall_ms_p50'] / summary['tick_ms_p50'] < 1.25, (
        phases, summary['tick_ms_p50'])


def children_policies(parent):
    """Return {process name: {policy of each of its threads}} of ``parent``'s children."""
    found = {}
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            with open(f'/proc/{pid}/stat') as f:
                ppid = int(f.read().rsplit(')', 1)[1].split()[1])
            if ppid != parent:
                continue
            with open(f'/proc/{pid}/comm') as f:
                name = f.read().strip()
            threads = set(thread_policies(int(pid)).values())
            if threads:  # none: it exited while being read; keep its last reading
                found[name] = threads
        except (OSError, ValueError):
            continue  # a process or thread that ended meanwhile
    return found


def agent_topics(node, agent):
    """Return the (subscribed, published) topic names of agent ``agent``'s node."""
    from rclpy.node import NodeNameNonExistentError
    namespace = f'/uav_{agent}'
    try:
        subscribed = node.get_subscriber_names_and_types_by_node('agent', namespace)
        published = node.get_publisher_names_and_types_by_node('agent', namespace)
    except NodeNameNonExistentError:  # not discovered yet
        return set(), set()
    return {n for n, _ in subscribed}, {n for n, _ in published}


def test_train_pushes_weights_that_every_agent_flies(ros_domain, ros_node, tmp_path):
    """
    A short train run: at least two weight versions reach every agent, and the graph is CTDE.

    While it runs, the live graph shows each agent subscribed to its own observation and
    policy only (not to world_state, transition or another agent's topics) and publishing
    its own action only.
    """
    run_dir = tmp_path / 'run'
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', 'train', '--worlds', '4',
               '--steps', '700', '--domain-id', str(ros_domain), '--run-dir', str(run_dir),
               '--set', 'training.learning_starts=200', '--set', 'learner.batch_size=32',
               '--set', 'swarm.weights_every_updates=10', '--set',
               'training.checkpoint_every=1000']
    launcher = subprocess.Popen(command, env=ros_environment(ros_domain), cwd=REPO_ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    node = ros_node('graph_probe')
    topics = {}
    try:
        deadline = time.monotonic() + 120
        while len(topics) < 5 and time.monotonic() < deadline and launcher.poll() is None:
            ros_node.executor.spin_once(timeout_sec=0.2)
            for agent in range(5):
                subscribed, published = agent_topics(node, agent)
                if f'/uav_{agent}/policy' in subscribed and f'/uav_{agent}/action' in published:
                    topics[agent] = (subscribed, published)
        policies = {}  # the last reading of each node's threads while the mission flies
        deadline = time.monotonic() + LAUNCH_TIMEOUT_S
        while launcher.poll() is None and time.monotonic() < deadline:
            policies.update(children_policies(launcher.pid))
            time.sleep(0.2)
        output, _ = launcher.communicate(timeout=LAUNCH_TIMEOUT_S)
    finally:
        if launcher.poll() is None:
            launcher.kill()
    assert launcher.returncode == 0, output + node_logs(run_dir)
    assert sorted(topics) == list(range(5)), 'the probe did not see every agent'
    # swarm.scheduling's default ('inherit'): every node keeps the launcher's policy (this
    # process's); tests/test_scheduling.py starts an agent under each policy.
    from uav_common import scheduling
    for name in ('sim', 'trainer', *(f'agent_{i}' for i in range(5))):
        assert policies[name] == {scheduling.current()}, policies
    for agent, (subscribed, published) in topics.items():
        ns = f'/uav_{agent}'
        assert subscribed == {f'{ns}/observation', f'{ns}/policy'}, subscribed
        assert published - {'/rosout', '/parameter_events'} == {f'{ns}/action'}, published
    versions = [int(line.split(',')[0]) for line in
                (run_dir / 'weights.csv').read_text().splitlines()[1:]]
    assert len(versions) >= 2 and versions == sorted(set(versions))
    for agent in range(5):
        log = (run_dir / 'logs' / f'agent_{agent}.log').read_text()
        assert re.search(r'flying weights v1$', log, re.M), log
        assert re.search(r'flying weights v2$', log, re.M), log
    summary = json.loads((run_dir / 'summary.json').read_text())
    # Every action the simulator got was flown with the trainer's weights (a train-mode
    # agent waits for its first). Not necessarily with v2 or later: on two cores the agents
    # outpace the learner, which falls behind by design, so its later versions can reach
    # the agents (their logs above) only after the last tick.
    assert min(summary['policy_versions']) >= 1 and '0' not in summary['version_first_seen']
    # The trainer learned from every tick, not only those that came before the sim left.
    assert 'training done: 2800 env steps' in (run_dir / 'logs' / 'trainer.log').read_text()
    assert summary['ticks'] == 700 and summary['fallbacks'] == 0
    assert (run_dir / 'checkpoints' / 'latest.pt').is_file()
    actors, world = load_actors(run_dir / 'policy.pt')
    assert actors.num_agents == 5 and world['num_uavs'] == 5
    trained, _ = load_actors(run_dir / 'checkpoints' / 'latest.pt')
    for name, tensor in trained.state_dict().items():
        assert np.array_equal(tensor.numpy(), actors.state_dict()[name].numpy()), name
    rows = (run_dir / 'metrics.csv').read_text().splitlines()
    assert rows[0] == 'wall_s,source,tick,env_steps,key,value'
    assert any(',trainer,' in r and ',losses/critic,' in r for r in rows)


def test_sigterm_to_run_swarm_leaves_no_process(ros_domain, tmp_path):
    """SIGTERM to run_swarm.sh mid-mission stops every process it started."""
    run_dir = tmp_path / 'run'
    script = subprocess.Popen(
        [REPO_ROOT / 'scripts' / 'run_swarm.sh', 'execute', '--checkpoint', POLICY,
         '--steps', '1000000', '--domain-id', str(ros_domain), '--run-dir', run_dir],
        env=ros_environment(ros_domain), cwd=REPO_ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        assert wait_for_line(run_dir / 'logs' / 'sim.log', 'graph connected', 120), (
            node_logs(run_dir))
        children = children_of(script.pid)  # the exec'ed launcher keeps the script's pid
        assert len(children) == 7, children  # sim, 5 agents, monitor
        script.send_signal(signal.SIGTERM)
        output, _ = script.communicate(timeout=60)
    finally:
        if script.poll() is None:
            os.killpg(script.pid, signal.SIGKILL)
    assert script.returncode == 130, output
    assert 'every process it started is stopped' in output
    assert output.strip().splitlines()[-1] == f'run folder: {run_dir}'
    assert (run_dir / 'FAILED').read_text().startswith('stopped')
    assert [pid for pid in children if alive(pid)] == []


def test_stopping_a_train_run_keeps_what_was_trained(ros_domain, tmp_path):
    """SIGTERM mid-training: the trainer checkpoints and writes policy.pt before it exits."""
    run_dir = tmp_path / 'run'
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', 'train', '--worlds', '2',
               '--steps', '1000000', '--domain-id', str(ros_domain), '--run-dir', str(run_dir),
               '--set', 'training.learning_starts=64', '--set', 'learner.batch_size=16',
               '--set', 'swarm.weights_every_updates=10']
    launcher = subprocess.Popen(command, env=ros_environment(ros_domain), cwd=REPO_ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert wait_for_line(run_dir / 'logs' / 'agent_0.log', 'flying weights v3\n', 120), (
            node_logs(run_dir))
        launcher.send_signal(signal.SIGTERM)
        output, _ = launcher.communicate(timeout=60)
    finally:
        if launcher.poll() is None:
            launcher.kill()
    assert launcher.returncode == 130, output
    assert 'stopped; saving what was trained' in (run_dir / 'logs' / 'trainer.log').read_text()
    actors, _ = load_actors(run_dir / 'policy.pt')
    saved, _ = load_actors(run_dir / 'checkpoints' / 'latest.pt')
    for name, tensor in saved.state_dict().items():
        assert np.array_equal(tensor.numpy(), actors.state_dict()[name].numpy()), name


def test_a_node_that_dies_fails_the_run_loudly(ros_domain, tmp_path):
    """Killing one agent mid-mission: the launcher names it, stops the rest, exits 1."""
    run_dir = tmp_path / 'run'
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', 'baseline', 'random',
               '--steps', '1000000', '--domain-id', str(ros_domain), '--run-dir', str(run_dir)]
    launcher = subprocess.Popen(command, env=ros_environment(ros_domain), cwd=REPO_ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert wait_for_line(run_dir / 'logs' / 'sim.log', 'graph connected', 120)
        children = children_of(launcher.pid)
        os.kill(node_pid(run_dir, 'agent_3'), signal.SIGKILL)
        output, _ = launcher.communicate(timeout=60)
    finally:
        if launcher.poll() is None:
            launcher.kill()
    assert launcher.returncode == 1, output
    assert 'agent_3 exited with status -9' in output
    assert [pid for pid in children if alive(pid)] == []


def test_sim_hovers_a_missing_agent_and_counts_it(processes, ros_domain, tmp_path):
    """An agent that stops answering: its UAV hovers, counted; the mission completes."""
    config = REPO_ROOT / 'ros_ws' / 'src' / 'uav_relay_sim' / 'config' / 'world.yaml'
    # 300 ticks: the kill lands while hundreds of ticks are still to fly (about 300 ticks/s
    # until then), each of them hovering agent 2 after a 0.1 s deadline.
    common = ['--params-file', config, '-p', 'swarm.action_timeout_s:=0.1',
              '-p', 'training.total_env_steps:=600', '-p', 'training.num_worlds:=2']
    sim = processes.start([sys.executable, '-m', 'uav_relay_sim.sim_node', '--ros-args',
                           *common, '-p', 'mode:=baseline', '-p', f'run_dir:={tmp_path}'],
                          ros_domain, 'sim')
    agents = [processes.start([sys.executable, '-m', 'uav_agent.agent_node', '--ros-args',
                               '-r', f'__ns:=/uav_{i}', *common, '-p', f'agent_id:={i}',
                               '-p', 'mode:=baseline', '-p', 'policy:=safe_greedy'],
                              ros_domain, f'agent_{i}') for i in range(5)]
    assert wait_for_line(sim.log_path, 'graph connected', 120), processes.logs()
    agents[2].kill()
    assert sim.wait(120) == 0, processes.logs()
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['ticks'] == 300
    by_agent = summary['fallbacks_by_agent']
    assert summary['fallbacks'] == sum(by_agent)
    # Agent 2 hovered from its kill on (some ticks fly before the kill lands), both worlds
    # of each tick; a loaded machine may make another agent miss a deadline now and then,
    # never as often.
    assert 2 * 5 <= by_agent[2] <= 2 * 300 and by_agent[2] % 2 == 0
    assert max(by_agent[:2] + by_agent[3:]) < by_agent[2]


@pytest.mark.slow  # one launcher process per case
def test_bad_arguments_are_named(tmp_path):
    """Unknown mode, baseline or node, a missing checkpoint or a bad config key: exit 2."""
    cases = [(['fly'], 'invalid choice'), (['baseline', 'nope'], 'baseline needs a name'),
             (['execute', '--checkpoint', tmp_path / 'missing.pt'], 'no such file'),
             (['execute', '--nodes', 'sim,cameras'], 'unknown'),
             (['execute', '--set', 'swarm.num_world=3'], 'unknown parameter swarm.num_world'),
             (['execute', '--uavs', '4'], 'UAVs: 5 in the model, 4 in the world')]
    for args, message in cases:
        result = subprocess.run([sys.executable, '-m', 'uav_bringup.uav_swarm', *map(str, args),
                                 '--run-dir', tmp_path / 'run'], capture_output=True, text=True,
                                cwd=REPO_ROOT, timeout=60)
        assert result.returncode == 2, (args, result.stderr)
        assert message in result.stderr, (args, result.stderr)
    assert not (tmp_path / 'run' / 'summary.json').exists()


def test_rejected_weights_leave_the_agent_flying_its_previous_ones(processes, ros_domain,
                                                                   ros_node):
    """Wrong shape, NaN, a bad digest or an old version: logged, and v1 keeps flying."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from uav_trainer.policy_file import agent_actor
    from uav_agent.policy_weights import weights_digest, weights_message
    from uav_msgs.msg import Action, Observation, PolicyWeights
    from uav_common import graph
    from uav_common.swarm_messages import observation_message
    from uav_relay_sim.world import RelayWorld

    config = REPO_ROOT / 'ros_ws' / 'src' / 'uav_relay_sim' / 'config' / 'world.yaml'
    agent = processes.start([sys.executable, '-m', 'uav_agent.agent_node', '--ros-args',
                             '-r', '__ns:=/uav_0', '--params-file', config,
                             '-p', 'agent_id:=0', '-p', 'mode:=execute'], ros_domain, 'agent')
    node = ros_node('weights_probe')
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    weights_pub = node.create_publisher(PolicyWeights, '/uav_0/policy',
                                        graph.qos_profile('policy', 'writer'))
    obs_pub = node.create_publisher(Observation, '/uav_0/observation', reliable)
    received = []
    action_sub = node.create_subscription(Action, '/uav_0/action', received.append, reliable)
    deadline = time.monotonic() + 60
    while (weights_pub.get_subscription_count() < 1 or obs_pub.get_subscription_count() < 1
           or action_sub.get_publisher_count() < 1):
        assert time.monotonic() < deadline, processes.logs()
        ros_node.executor.spin_once(timeout_sec=0.1)

    from uav_trainer.q_network import StackedQNetwork
    world = WorldConfig()
    # Actors of the agent's own default architecture in the world.yaml world (the released
    # model flies another observation), with their normalisation statistics set.
    actors = StackedQNetwork(5, world.obs_dim, world.num_actions, (128, 128),
                             generator=torch.Generator().manual_seed(4))
    actors.obs_norm.update(torch.randn(200, 5, world.obs_dim) * 20)
    good = {k: v.numpy() for k, v in actors.agent_tensors(0).items()}
    arch = 'mlp:128-128'

    def send(version, tensors, digest_of=None, expect='rejected weights'):
        message = weights_message(0, version, arch, world.obs_dim, world.num_actions, tensors)
        if digest_of is not None:
            message.digest = weights_digest(0, version, arch, digest_of)
        weights_pub.publish(message)
        text = f'{expect} v{version}' + ('\n' if expect == 'flying weights' else ':')
        assert wait_for_line(agent.log_path, text, 30), processes.logs()

    send(1, good, expect='flying weights')
    wrong_shape = dict(good, **{'net.0.weight': good['net.0.weight'][:-1]})
    send(2, wrong_shape)
    with_nan = dict(good, **{'net.2.bias': np.full_like(good['net.2.bias'], np.nan)})
    send(3, with_nan)
    other = {k: v + 1.0 for k, v in good.items()}
    send(4, other, digest_of=good)  # tensors changed after signing
    send(1, other)  # a valid message, but not newer than the current v1
    log = agent.log_path.read_text()
    for reason in ('has shape', 'non-finite', 'digest mismatch', 'not newer'):
        assert reason in log, reason

    state = RelayWorld(world, 3).reset(5)
    obs, mask = state.observations[:, 0], state.action_mask[:, 0]
    obs_pub.publish(observation_message(7, 0, obs, mask, np.ones(3, bool), 7.0))
    deadline = time.monotonic() + 30
    while not received and time.monotonic() < deadline:
        ros_node.executor.spin_once(timeout_sec=0.1)
    assert received, processes.logs()
    action = received[-1]
    assert (action.tick, action.policy_version, action.policy_name) == (7, 1, 'ctde')
    expected = agent_actor(actors, 0).greedy(obs, mask)
    assert list(action.actions) == expected.tolist()
