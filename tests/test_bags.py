"""
Bags: recorded missions are real rosbag2 v9 MCAP bags, complete, recoverable, trainable.

A baseline mission is recorded once per module through the launcher (``--record``); the
tests read it back two independent ways, check its metadata field by field, train from it
offline, and feed it bad copies of itself.
"""

import json
import re
import shutil
import signal
import subprocess
import sys
import time

import domain_coordinator
from helpers import patience, REPO_ROOT, ros_environment
import numpy as np
import pytest
from uav_common import fastdds_shm
from uav_common.bags import BagError, read_metadata, recover, SplitBagWriter, typestore
import yaml

WORLDS, TICKS, SEED = 2, 100, 3
MSG_DIR = REPO_ROOT / 'ros_ws' / 'install' / 'uav_msgs' / 'share' / 'uav_msgs' / 'msg'
CONFIG = REPO_ROOT / 'ros_ws' / 'src' / 'uav_relay_sim' / 'config' / 'world.yaml'


def launch(*args, domain_id, run_dir, timeout=patience(180)):
    """Run the launcher to its end; return the CompletedProcess."""
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', *map(str, args),
               '--domain-id', str(domain_id), '--run-dir', str(run_dir)]
    return subprocess.run(command, env=ros_environment(domain_id), cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='module')
def mission(tmp_path_factory):
    """Record one safe_greedy mission of WORLDS x TICKS; return its run folder."""
    run_dir = tmp_path_factory.mktemp('mission') / 'run'
    with domain_coordinator.domain_id() as domain:
        result = launch('baseline', 'safe_greedy', '--worlds', WORLDS, '--steps', TICKS,
                        '--seed', SEED, '--record', domain_id=domain, run_dir=run_dir)
    assert result.returncode == 0, result.stderr + ''.join(
        p.read_text() for p in (run_dir / 'logs').glob('*.log'))
    return run_dir


@pytest.mark.graph  # the module-scoped mission fixture flies one
def test_every_message_reads_back_with_rosbags_and_with_mcap_alone(mission):
    """The rosbags reader and mcap + mcap-ros2-support (embedded schemas only) agree."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    bag = mission / 'bag'
    with AnyReader([bag], default_typestore=typestore()) as reader:
        ours = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in
                reader.messages()]
    theirs = []
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as stream:
            for schema, channel, message, decoded in make_reader(
                    stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
                theirs.append((channel.topic, message.log_time, decoded))
    assert len(ours) == len(theirs) > 0
    ours.sort(key=lambda m: (m[1], m[0]))
    theirs.sort(key=lambda m: (m[1], m[0]))
    for (topic, stamp, a), (topic2, stamp2, b) in zip(ours, theirs):
        assert (topic, stamp) == (topic2, stamp2)
        if topic == '/transition':
            assert a.tick == b.tick
            assert np.array_equal(a.state, np.asarray(b.state, dtype=np.float32))
            assert list(a.actions) == list(b.actions)
        if topic == '/world_state':
            assert np.array_equal(a.uav_positions, np.asarray(b.uav_positions))


@pytest.mark.graph  # the module-scoped mission fixture flies one
def test_the_recorder_logs_its_scheduling_policy(mission):
    """swarm.scheduling's default ('inherit') leaves the recorder under the launcher's."""
    from uav_common import scheduling
    log = (mission / 'logs' / 'recorder.log').read_text()
    expected = f'recording \\d+ topics to .*, scheduling {scheduling.current()}$'
    assert re.search(expected, log, re.M), log


def test_recorded_counts_equal_published_and_ticks_are_contiguous(mission):
    """Every tick of every recorded topic is there once, in order (a clean stop drains)."""
    from rosbags.highlevel import AnyReader
    ticks = {}
    with AnyReader([mission / 'bag'], default_typestore=typestore()) as reader:
        for connection, _, raw in reader.messages():
            if connection.topic != '/metrics':
                message = reader.deserialize(raw, connection.msgtype)
                if connection.topic == '/viz/markers':  # stamped with the simulated time
                    stamp = message.markers[0].header.stamp
                    ticks.setdefault(connection.topic, []).append(
                        round(stamp.sec + stamp.nanosec * 1e-9))
                else:
                    ticks.setdefault(connection.topic, []).append(message.tick)
    expected = {'/transition', '/world_state', '/viz/markers'} | {
        f'/uav_{i}/{kind}' for i in range(5) for kind in ('observation', 'action')}
    assert set(ticks) == expected
    for topic, recorded in ticks.items():
        assert recorded == list(range(TICKS)), topic
    summary = json.loads((mission / 'summary.json').read_text())
    assert summary['ticks'] == TICKS


@pytest.mark.graph  # the module-scoped mission fixture flies one
def test_recorded_markers_decode_from_the_bag_alone_and_match_the_mission(mission):
    """/viz/markers read with mcap + mcap-ros2-support only: world 0 where mission.npz has it."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    recorded = np.load(mission / 'mission.npz')
    seen = 0
    for path in sorted((mission / 'bag').glob('*.mcap')):
        with open(path, 'rb') as stream:
            for schema, _, _, decoded in make_reader(
                    stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=['/viz/markers']):
                assert schema.name == 'visualization_msgs/msg/MarkerArray'
                markers = {(m.ns, m.id): m for m in decoded.markers}
                stamp = markers[('uavs', 0)].header.stamp
                tick = round(stamp.sec + stamp.nanosec * 1e-9)
                assert all(m.header.frame_id == 'map' for m in decoded.markers)
                assert len(markers[('uavs', 0)].points) == 5
                assert len(markers[('jammers', 1)].points) == 0  # a sphere per jammer
                centres = [[p.x, p.y, p.z] for p in markers[('jammer_centres', 0)].points]
                np.testing.assert_allclose(centres, recorded['jammer_positions'])
                if tick == 0:  # the start, before any step (mission.npz rows are after one)
                    assert not markers[('relay_links', 0)].points
                    continue
                row = tick - 1
                for ns, key in (('uavs', 'uav_positions'), ('sources', 'source_positions'),
                                ('destinations', 'destination_positions')):
                    points = [[p.x, p.y, p.z] for p in markers[(ns, 0)].points]
                    np.testing.assert_allclose(points, recorded[key][row], rtol=0, atol=1e-4)
                links = markers[('relay_links', 0)].points
                served = np.flatnonzero(recorded['assignment'][row] >= 0)
                assert len(links) == 4 * len(served)  # S -> UAV, UAV -> D per served pair
                for k, n in enumerate(served):
                    relay = recorded['uav_positions'][row][recorded['assignment'][row][n]]
                    np.testing.assert_allclose([links[4 * k + 1].x, links[4 * k + 1].y,
                                                links[4 * k + 1].z], relay, atol=1e-4)
                seen += 1
    assert seen == TICKS - 1


def test_metadata_is_rosbag2_jazzy_version_9(mission):
    """metadata.yaml field by field: layout, counts, QoS as maps of strings, real hashes."""
    meta = yaml.safe_load((mission / 'bag' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert set(info) == {'version', 'storage_identifier', 'relative_file_paths', 'duration',
                         'starting_time', 'message_count', 'topics_with_message_count',
                         'compression_format', 'compression_mode', 'files', 'custom_data',
                         'ros_distro'}
    assert (info['version'], info['storage_identifier'], info['ros_distro']) == (
        9, 'mcap', 'jazzy')
    assert info['relative_file_paths'] == [f['path'] for f in info['files']]
    for path in info['relative_file_paths']:
        assert (mission / 'bag' / path).is_file()
    counts = {e['topic_metadata']['name']: e['message_count']
              for e in info['topics_with_message_count']}
    assert sum(counts.values()) == info['message_count'] == sum(
        f['message_count'] for f in info['files'])
    assert counts['/transition'] == TICKS
    for entry in info['topics_with_message_count']:
        topic = entry['topic_metadata']
        assert set(topic) == {'name', 'type', 'serialization_format', 'offered_qos_profiles',
                              'type_description_hash'}
        assert topic['serialization_format'] == 'cdr'
        package, _, name = topic['type'].split('/')
        if package == 'uav_msgs':  # the hash rosidl computed when it built the package
            built = json.loads((MSG_DIR / f'{name}.json').read_text())['type_hashes'][0]
            assert topic['type_description_hash'] == built['hash_string']
        profiles = topic['offered_qos_profiles']
        assert isinstance(profiles, list) and profiles
        # Actions are latched (a recorder matched late gets tick 0 still), the rest not.
        durability = 'transient_local' if topic['name'].endswith('/action') else 'volatile'
        for qos in profiles:
            assert qos['reliability'] == 'reliable' and qos['durability'] == durability
            assert qos['liveliness'] == 'automatic'
            assert set(qos['deadline']) == {'sec', 'nsec'}
    assert isinstance(info['duration']['nanoseconds'], int)


def test_stored_qos_is_what_the_live_publishers_offer(ros_domain, ros_node, tmp_path):
    """In a train run the latched weights topic is stored transient_local, the rest volatile."""
    run_dir = tmp_path / 'run'
    command = [sys.executable, '-m', 'uav_bringup.uav_swarm', 'train', '--worlds', '2',
               '--steps', '400', '--record', '--domain-id', str(ros_domain), '--run-dir',
               str(run_dir), '--set', 'training.learning_starts=32', '--set',
               'learner.batch_size=16', '--set', 'swarm.weights_every_updates=20']
    launcher = subprocess.Popen(command, env=ros_environment(ros_domain), cwd=REPO_ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    node = ros_node('qos_probe')
    live = {}
    try:
        deadline = time.monotonic() + 120
        while len(live) < 3 and time.monotonic() < deadline and launcher.poll() is None:
            ros_node.executor.spin_once(timeout_sec=0.2)
            for topic in ('/uav_1/policy', '/transition', '/uav_1/observation'):
                infos = node.get_publishers_info_by_topic(topic)
                if infos:
                    live[topic] = infos[0].qos_profile
        output, _ = launcher.communicate(timeout=patience(180))
    finally:
        if launcher.poll() is None:
            launcher.kill()
    assert launcher.returncode == 0, output
    assert len(live) == 3
    stored = {e['topic_metadata']['name']: e['topic_metadata']['offered_qos_profiles'][0]
              for e in read_metadata(run_dir / 'bag')['topics_with_message_count']}
    for topic, profile in live.items():
        assert stored[topic]['reliability'] == profile.reliability.name.lower(), topic
        assert stored[topic]['durability'] == profile.durability.name.lower(), topic
    assert stored['/uav_1/policy']['durability'] == 'transient_local'
    assert stored['/transition']['durability'] == 'volatile'


def test_a_recorder_matched_late_still_records_the_first_action(
        processes, ros_domain, ros_node, tmp_path):
    """
    An agent acts on tick 0 before the recorder exists; the bag still holds that action.

    DDS matching is not symmetric: the recorder can hold an agent's writer while that
    writer does not hold the recorder yet, and a volatile writer then never sends it tick 0.
    """
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosbags.highlevel import AnyReader
    from uav_msgs.msg import Action, Observation
    from uav_common.swarm_messages import observation_message
    from uav_common.world_config import load_world_config
    world = load_world_config(CONFIG)
    processes.start([sys.executable, '-m', 'uav_agent.agent_node', '--ros-args', '-r',
                     '__ns:=/uav_0', '--params-file', CONFIG, '-p', 'agent_id:=0',
                     '-p', 'mode:=execute'], ros_domain, 'agent_0')
    node = ros_node('fake_sim')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    observations = node.create_publisher(Observation, '/uav_0/observation', qos)
    actions = []
    node.create_subscription(Action, '/uav_0/action', actions.append, qos)
    deadline = time.monotonic() + 60
    while not actions:
        assert time.monotonic() < deadline, processes.logs()
        if observations.get_subscription_count():
            observations.publish(observation_message(
                0, 0, np.zeros((2, world.obs_dim), np.float32),
                np.ones((2, world.num_actions), bool), np.ones(2, bool), 0.0))
        ros_node.executor.spin_once(timeout_sec=0.5)
    bag = tmp_path / 'bag'
    recorder = processes.start([sys.executable, '-m', 'uav_recorder.recorder_node',
                                '--ros-args', '--params-file', CONFIG, '-p', f'bag:={bag}',
                                '-p', "topics:=['/uav_0/action']"], ros_domain, 'recorder')
    deadline = time.monotonic() + 60
    while 'recording /uav_0/action' not in recorder.log_path.read_text():
        assert time.monotonic() < deadline, processes.logs()
        time.sleep(0.1)
    time.sleep(2.0)  # time for the late match and the resend of the history
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(30) == 0, processes.logs()
    with AnyReader([bag], default_typestore=typestore()) as reader:
        recorded = [reader.deserialize(raw, c.msgtype).tick
                    for c, _, raw in reader.messages()]
    assert recorded[:1] == [0], processes.logs()


def test_sigkill_then_recover_keeps_every_flushed_message(processes, ros_domain, tmp_path):
    """A recorder killed mid-mission: recover gives a readable bag, ticks from 0 on, no gap."""
    from rosbags.highlevel import AnyReader
    bag = tmp_path / 'bag'
    common = ['--params-file', CONFIG, '-p', 'training.total_env_steps:=1600000',
              '-p', 'training.num_worlds:=16']
    # Splits of 3 MiB: the open split holds flushed 1 MiB chunks when the kill comes.
    processes.start([sys.executable, '-m', 'uav_recorder.recorder_node', '--ros-args',
                     *common, '-p', f'bag:={bag}', '-p', 'split_max_bytes:=3000000'],
                    ros_domain, 'recorder')
    processes.start([sys.executable, '-m', 'uav_relay_sim.sim_node', '--ros-args', *common,
                     '-p', 'mode:=baseline', '-p', 'record:=true'], ros_domain, 'sim')
    for i in range(5):
        processes.start([sys.executable, '-m', 'uav_agent.agent_node', '--ros-args', '-r',
                         f'__ns:=/uav_{i}', *common, '-p', f'agent_id:={i}',
                         '-p', 'mode:=baseline', '-p', 'policy:=random'],
                        ros_domain, f'agent_{i}')

    def open_split_bytes():
        files = list(bag.glob('.split_*/*.mcap'))
        return files[0].stat().st_size if files else 0

    deadline = time.monotonic() + 180
    while len(list(bag.glob('*.mcap'))) < 1 or open_split_bytes() < 1.5 * 2**20:
        assert time.monotonic() < deadline, processes.logs()
        time.sleep(0.1)
    recorder = processes.processes[0]
    segments = processes.kill(recorder)  # its shared memory removed as the launcher does
    assert len(segments) == 1, segments
    assert not any((fastdds_shm.SHM_DIR / name).exists() for name in segments)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='uav_bag recover'):
        read_metadata(bag)
    result = subprocess.run([sys.executable, '-m', 'uav_recorder.uav_bag', 'recover', bag],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    salvaged = int(re.search(r'recovered (\d+) messages', result.stdout).group(1))
    from_open_split = int(re.search(r'\.split_\d+/\S+: (\d+) messages',
                                    result.stdout).group(1))
    assert from_open_split > 0, result.stdout  # its flushed chunks were kept
    info = read_metadata(bag)
    assert info['message_count'] == salvaged > 0 and len(info['files']) >= 2
    ticks = []
    with AnyReader([bag], default_typestore=typestore()) as reader:
        transitions = [c for c in reader.connections if c.topic == '/transition']
        for connection, _, raw in reader.messages(connections=transitions):
            ticks.append(reader.deserialize(raw, connection.msgtype).tick)
    assert ticks == list(range(len(ticks))) and len(ticks) > 20


def test_sigterm_to_the_recorder_keeps_every_message_published(processes, ros_domain,
                                                               tmp_path):
    """The recorder alone gets SIGTERM after a mission: its counts equal the published ones."""
    bag = tmp_path / 'bag'
    common = ['--params-file', CONFIG, '-p', 'training.total_env_steps:=600',
              '-p', 'training.num_worlds:=4']
    recorder = processes.start([sys.executable, '-m', 'uav_recorder.recorder_node',
                                '--ros-args', *common, '-p', f'bag:={bag}'],
                               ros_domain, 'recorder')
    sim = processes.start([sys.executable, '-m', 'uav_relay_sim.sim_node', '--ros-args',
                           *common, '-p', 'mode:=baseline', '-p', 'record:=true',
                           '-p', f'run_dir:={tmp_path}'], ros_domain, 'sim')
    for i in range(5):
        processes.start([sys.executable, '-m', 'uav_agent.agent_node', '--ros-args', '-r',
                         f'__ns:=/uav_{i}', *common, '-p', f'agent_id:={i}',
                         '-p', 'mode:=baseline', '-p', 'policy:=random'],
                        ros_domain, f'agent_{i}')
    assert sim.wait(120) == 0, processes.logs()
    recorder.send_signal(signal.SIGTERM)
    assert recorder.wait(30) == 0, processes.logs()
    counts = {e['topic_metadata']['name']: e['message_count']
              for e in read_metadata(bag)['topics_with_message_count']}
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['ticks'] == 150
    agents = [f'/uav_{i}/{kind}' for i in range(5) for kind in ('observation', 'action')]
    for topic in ('/transition', '/world_state', *agents):
        assert counts[topic] == 150, topic
    assert 'bag closed' in recorder.log_path.read_text()


def in_process_transitions(world_config, policy_name, worlds, ticks, seed):
    """Yield the transitions sim_node produces for a baseline mission, computed here."""
    from uav_agent.baselines import make_baseline
    from uav_common.policy_interface import PolicyView
    from uav_relay_sim.world import RelayWorld
    world = RelayWorld(world_config, worlds)
    current = world.reset(seed, world_ids=np.arange(worlds))
    policy = make_baseline(policy_name, world_config, seed=seed)
    for _ in range(ticks):
        actions = policy(PolicyView(current.observations, current.action_mask,
                                    world.snapshot()))
        step = world.step(np.asarray(actions))
        yield {'state': current.state, 'observations': current.observations,
               'actions': step.info['applied_actions'],
               'global_terms': step.info['global_terms'].astype(np.float32),
               'individual_terms': step.info['individual_terms'].astype(np.float32),
               'next_state': step.state, 'next_observations': step.observations,
               'next_action_mask': step.action_mask, 'terminated': step.terminated,
               'truncated': step.truncated}
        done = step.terminated | step.truncated
        current = world.reset_worlds(done) if done.any() else step


@pytest.mark.graph  # the module-scoped mission fixture flies one
def test_offline_training_from_the_bag_equals_in_process_training(mission, tmp_path):
    """uav_train --from-bag = the learner fed the same transitions in-process, bit for bit."""
    from uav_trainer.policy_file import load_actors
    from uav_trainer.bag_training import TransitionTrainer
    from uav_common.registry import resolve_sections
    sets = ['training.learning_starts=64', 'learner.batch_size=16',
            'training.update_to_data_ratio=1.0', 'training.eval_episodes=1',
            f'training.total_env_steps={WORLDS * TICKS}']
    result = subprocess.run(
        [sys.executable, '-m', 'uav_trainer.uav_train', '--from-bag', mission / 'bag',
         '--run-dir', tmp_path / 'offline', *[a for s in sets[:-1] for a in ('--set', s)]],
        capture_output=True, text=True, cwd=REPO_ROOT, timeout=patience(300))
    assert result.returncode == 0, result.stderr
    assert (tmp_path / 'offline' / 'summary.json').is_file()
    sections = resolve_sections([mission / 'config.yaml'], sets)
    trainer = TransitionTrainer(sections, tmp_path / 'inprocess', in_process_transitions(
        sections['world'], 'safe_greedy', WORLDS, TICKS, SEED))
    trainer.run()
    assert trainer.learner.updates > 50
    offline, _ = load_actors(tmp_path / 'offline' / 'policy.pt')
    inprocess, _ = load_actors(tmp_path / 'inprocess' / 'policy.pt')
    for name, tensor in inprocess.state_dict().items():
        assert np.array_equal(tensor.numpy(), offline.state_dict()[name].numpy()), name


def from_bag(bag, run_dir):
    """Run uav_train --from-bag; return the CompletedProcess."""
    return subprocess.run([sys.executable, '-m', 'uav_trainer.uav_train', '--from-bag', bag,
                           '--run-dir', run_dir, '--set', 'training.learning_starts=64'],
                          capture_output=True, text=True, cwd=REPO_ROOT, timeout=patience(300))


@pytest.mark.graph  # the module-scoped mission fixture flies one
def test_bad_bags_are_named_and_leave_no_finished_run(mission, tmp_path):
    """Truncated, corrupt, other version, no metadata, no transitions: a clear error."""
    def copy(name):
        target = tmp_path / name
        shutil.copytree(mission / 'bag', target)
        return target, sorted(target.glob('*.mcap'))[0]

    truncated, file = copy('truncated')
    data = file.read_bytes()
    file.write_bytes(data[:len(data) // 2])
    corrupt, file = copy('corrupt')
    file.write_bytes(b'\0' * 64 + data[64:len(data) // 3] + bytes(range(256)) * 10)
    old, _ = copy('old')
    meta = old / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('version: 9', 'version: 5', 1).replace(
        'ros_distro: jazzy', 'ros_distro: foxy'))
    missing, _ = copy('missing')
    (missing / 'metadata.yaml').unlink()
    empty = tmp_path / 'empty'
    writer = SplitBagWriter(empty)
    writer.close()
    cases = [(truncated, 'uav_bag recover'), (corrupt, 'uav_bag recover'),
             (old, 'version 5'), (missing, 'metadata.yaml: missing'),
             (empty, 'no /transition messages')]
    for bag, message in cases:
        run_dir = tmp_path / f'run_{bag.name}'
        result = from_bag(bag, run_dir)
        assert result.returncode == 2, (bag.name, result.stderr)
        assert message in result.stderr and str(bag) in result.stderr, (
            bag.name, result.stderr)
        assert not (run_dir / 'summary.json').exists()
        assert not (run_dir / 'policy.pt').exists()


def test_recover_keeps_what_a_file_cut_anywhere_still_holds(mission, tmp_path):
    """A split cut at any byte: recover never fails and keeps every whole chunk before it."""
    from uav_common.bags import scan_mcap
    source = sorted((mission / 'bag').glob('*.mcap'))[0]
    data = source.read_bytes()
    whole = len(scan_mcap(source)[2])
    previous = -1
    for cut in (4, 20, len(data) // 3, 2 * len(data) // 3, len(data) - 30, len(data) - 1):
        bag = tmp_path / f'cut_{cut}'
        bag.mkdir()
        (bag / 'cut_0.mcap').write_bytes(data[:cut])
        report = recover(bag)
        assert 0 <= report['messages'] <= whole
        assert report['messages'] >= previous  # a longer file never yields fewer
        previous = report['messages']
        if report['messages']:
            assert read_metadata(bag)['message_count'] == report['messages']
    assert previous == whole  # only the footer was cut: nothing lost


def test_split_writer_splits_and_recover_rebuilds_metadata(tmp_path):
    """Size splits give several complete files; recover rebuilds the same metadata."""
    from uav_common.graph import recorded_topics
    from uav_common.swarm_messages import metrics_message
    from rclpy.serialization import serialize_message
    bag = tmp_path / 'bag'
    writer = SplitBagWriter(bag, max_bytes=2000)
    writer.add_topic('/metrics', recorded_topics(1)['/metrics'], [])
    for tick in range(100):
        message = metrics_message('sim', tick, tick, {'x': float(tick), 'y': 2.0}, 0.0)
        writer.write('/metrics', 1000 + tick, serialize_message(message))
    writer.close()
    info = read_metadata(bag)
    assert len(info['files']) > 3 and info['message_count'] == 100
    (bag / 'metadata.yaml').unlink()
    report = recover(bag)
    assert report['messages'] == 100
    again = read_metadata(bag)
    assert again['message_count'] == 100
    assert [f['message_count'] for f in again['files']] == [
        f['message_count'] for f in info['files']]


def test_uav_bag_info_and_play_with_the_recorded_qos(mission, ros_node, ros_domain):
    """uav_bag info lists the topics; play is received by a subscriber with the same QoS."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from uav_msgs.msg import Transition
    result = subprocess.run([sys.executable, '-m', 'uav_recorder.uav_bag', 'info',
                             mission / 'bag'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and '/transition' in result.stdout
    assert re.search(rf'/transition\s+{TICKS}\s+uav_msgs/msg/Transition', result.stdout)
    node = ros_node('play_probe')
    received = []
    node.create_subscription(Transition, '/transition', received.append,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    player = subprocess.Popen(
        [sys.executable, '-m', 'uav_recorder.uav_bag', 'play', mission / 'bag', '--rate',
         '20', '--topics', '/transition', '--delay', '3'], env=ros_environment(ros_domain),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    qos = None
    deadline = time.monotonic() + 90
    while player.poll() is None and time.monotonic() < deadline:
        ros_node.executor.spin_once(timeout_sec=0.1)
        infos = node.get_publishers_info_by_topic('/transition')
        qos = infos[0].qos_profile if infos else qos
    for _ in range(20):
        ros_node.executor.spin_once(timeout_sec=0.05)
    output = player.communicate()[0]
    assert player.returncode == 0, output
    assert f'played {TICKS} messages' in output
    assert [m.tick for m in received] == list(range(TICKS))
    assert qos is not None and qos.reliability == ReliabilityPolicy.RELIABLE


def test_a_definition_recorded_before_a_change_is_named():
    """An Observation recorded before it carried a tag: ``auth_tag added``; today's: ''."""
    from uav_common.bags import changed_definition, uav_msgs_dir
    current = (uav_msgs_dir() / 'Observation.msg').read_text()
    assert changed_definition('uav_msgs/msg/Observation', current) == ''
    before = current.replace('uint8[32] auth_tag\n', '')
    assert changed_definition('uav_msgs/msg/Observation', before) == (
        'uav_msgs/msg/Observation: auth_tag added')
    action = (uav_msgs_dir() / 'Action.msg').read_text()
    assert changed_definition('uav_msgs/msg/Action', action.replace(
        'uint8[32] observation_tag', '')) == 'uav_msgs/msg/Action: observation_tag added'
    assert changed_definition('visualization_msgs/msg/MarkerArray', 'anything') == ''
