"""What people look at: /viz/markers' bytes, the mission animation, uav_evaluate --animate."""

import subprocess
import sys

from helpers import REPO_ROOT
import numpy as np
from PIL import Image
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from uav_agent.baselines import make_baseline
from uav_bringup.mission_plots import animate_mission, MAX_FRAMES
from uav_common.registry import resolve_sections
from uav_relay_sim.evaluation import evaluate, MissionTrace
from uav_relay_sim.viz_markers import dominance_radius_m, markers_message, NAMESPACES
from uav_relay_sim.viz_markers import power_color
from uav_relay_sim.world import RelayWorld
from visualization_msgs.msg import Marker, MarkerArray


def stepped_world(scenario, num_worlds=3, steps=4):
    """Return a world of ``scenario`` after a few safe_greedy steps, and the last Step."""
    sections = resolve_sections([], scenario=scenario)
    world = RelayWorld(sections['world'], num_worlds)
    current = world.reset(4)
    policy = make_baseline('safe_greedy', sections['world'], sections['baselines'])
    from uav_common.policy_interface import PolicyView
    step = None
    for _ in range(steps):
        view = PolicyView(current.observations, current.action_mask, world.snapshot(), world)
        step = current = world.step(np.asarray(policy(view)))
    return world, step


@pytest.mark.parametrize('scenario', ['paper', 'large', 'crowded', 'one_pair_per_uav'])
def test_marker_bytes_are_the_message_rclpy_reads_and_writes(scenario):
    """Our CDR is what rclpy decodes to the intended MarkerArray and encodes the same way."""
    world, step = stepped_world(scenario)
    c = world.config
    snapshot = world.snapshot()
    data = markers_message(snapshot, 2, c, 3.25, step.info)
    message = deserialize_message(data, MarkerArray)
    again = serialize_message(message)
    assert len(again) == len(data)
    assert deserialize_message(again, MarkerArray) == message
    markers = {(m.ns, m.id): m for m in message.markers}
    assert {ns for ns, _ in markers} == set(NAMESPACES)
    assert len(message.markers) == c.num_uavs + c.num_jammers + 6
    for marker in message.markers:
        assert marker.header.frame_id == 'map' and marker.action == Marker.ADD
        assert (marker.header.stamp.sec, marker.header.stamp.nanosec) == (3, 250_000_000)
        assert marker.pose.orientation.w == 1.0

    def xyz(marker):
        return np.array([[p.x, p.y, p.z] for p in marker.points]).reshape(-1, 3)
    np.testing.assert_array_equal(xyz(markers[('uavs', 0)]), snapshot['uav_positions'][2])
    np.testing.assert_array_equal(xyz(markers[('sources', 0)]), snapshot['source_positions'][2])
    np.testing.assert_array_equal(xyz(markers[('destinations', 0)]),
                                  snapshot['destination_positions'][2])
    assert markers[('uavs', 0)].type == Marker.SPHERE_LIST
    assert len(markers[('uavs', 0)].colors) == c.num_uavs
    assert markers[('uav_labels', c.num_uavs - 1)].text == f'uav_{c.num_uavs - 1}'
    pairs = xyz(markers[('pairs', 0)])
    np.testing.assert_array_equal(pairs[1::2], snapshot['destination_positions'][2])
    assignment = step.info['assignment'][2]
    served = np.flatnonzero(assignment >= 0)
    links = xyz(markers[('relay_links', 0)])
    assert len(links) == 4 * len(served) == len(markers[('relay_links', 0)].colors)
    np.testing.assert_array_equal(links[1::4], snapshot['uav_positions'][2][assignment[served]])
    for j, (x, y, z) in enumerate(c.jammers()):
        sphere = markers[('jammers', j)]
        assert sphere.type == Marker.SPHERE and 0 < sphere.color.a < 1
        assert (sphere.pose.position.x, sphere.pose.position.y) == (x, y)
        assert sphere.scale.x == pytest.approx(2 * dominance_radius_m(c))


def test_markers_before_the_first_step_have_no_links_and_power_shows():
    """Tick 0 (no info): no relay links; UAV colours follow their transmit power."""
    world, step = stepped_world('paper', num_worlds=1, steps=1)
    c = world.config
    snapshot = world.snapshot()
    message = deserialize_message(markers_message(snapshot, 0, c, 0.0, None), MarkerArray)
    links = [m for m in message.markers if m.ns == 'relay_links'][0]
    assert not links.points and not links.colors
    uavs = [m for m in message.markers if m.ns == 'uavs'][0]
    power = snapshot['uav_tx_power'][0]
    colours = [(round(k.r, 3), round(k.g, 3), round(k.b, 3)) for k in uavs.colors]
    for level_a, colour_a, level_b, colour_b in zip(power, colours, power[1:], colours[1:]):
        assert (colour_a == colour_b) == (level_a == level_b)


def test_the_dominance_radius_is_where_the_jammer_is_louder():
    """At the radius, the jammer's power equals a top-power UAV overhead at mid altitude."""
    c = resolve_sections([])['world']
    r = dominance_radius_m(c)
    h_mid = (c.altitude_min_m + c.altitude_max_m) / 2
    alpha = c.path_loss_exponent
    assert c.jammer_power_w * r ** -alpha == pytest.approx(max(c.power_levels_w) * h_mid ** -alpha)


def trace_episode(scenario='paper', seed=7):
    """Return MissionTrace arrays of safe_greedy's episode 0 (and the world config)."""
    sections = resolve_sections([], scenario=scenario)
    trace = MissionTrace(sections['world'])
    policy = make_baseline('safe_greedy', sections['world'], sections['baselines'])
    evaluate(policy, sections['world'], 3, seed, num_worlds=3, observer=trace)
    return trace.arrays(), sections['world']


def test_mission_trace_keeps_episode_zero_as_a_mission_npz_does():
    """The traced episode is the one a single world of that seed flies, step by step."""
    arrays, c = trace_episode()
    assert len(arrays['uav_positions']) == c.episode_length
    assert arrays['episode_ends'][-1] and not arrays['episode_ends'][:-1].any()
    world = RelayWorld(c, 1)
    current = world.reset(7, world_ids=[0])
    policy = make_baseline('safe_greedy', c)
    from uav_common.policy_interface import PolicyView
    for t in range(5):
        view = PolicyView(current.observations, current.action_mask, world.snapshot(), world)
        current = step = world.step(np.asarray(policy(view)))
        np.testing.assert_allclose(arrays['uav_positions'][t],
                                   world.snapshot()['uav_positions'][0], atol=1e-4)
        np.testing.assert_array_equal(arrays['assignment'][t], step.info['assignment'][0])
        np.testing.assert_allclose(arrays['uav_tx_power'][t],
                                   world.snapshot()['uav_tx_power'][0])


def test_animation_has_a_frame_per_tick_and_is_small(tmp_path):
    """mission.gif: one frame per tick (at most MAX_FRAMES), a few hundred kB for 100."""
    arrays, c = trace_episode('contested')
    path = animate_mission(arrays, tmp_path / 'mission.gif')
    assert path.stat().st_size < 5e6
    with Image.open(path) as image:
        assert image.n_frames == c.episode_length
        first = np.asarray(image.convert('RGB'))
        image.seek(60)
        later = np.asarray(image.convert('RGB'))
    assert (first != later).any()  # things move
    short = {**arrays, **{k: arrays[k][:3] for k in arrays if np.ndim(arrays[k]) and
                          len(arrays[k]) == c.episode_length}}
    with Image.open(animate_mission(short, tmp_path / 'short.gif', max_frames=2)) as image:
        assert image.n_frames == 2
    assert MAX_FRAMES >= 100
    assert not list(tmp_path.glob('*.tmp*'))


def test_animation_draws_the_uavs_where_they_are(tmp_path):
    """A UAV flown from the lower left to the upper right moves so in the frames."""
    arrays, c = trace_episode()
    arrays = {k: np.asarray(v)[:2] if np.ndim(v) and len(v) == c.episode_length else v
              for k, v in arrays.items()}
    path_xy = np.array([[15.0, 15.0], [105.0, 105.0]])
    arrays['uav_positions'] = arrays['uav_positions'].copy()
    arrays['uav_positions'][:, :, :2] = path_xy[:, None]  # every UAV on the same spot
    arrays['uav_tx_power'] = np.full_like(arrays['uav_tx_power'], arrays['power_levels_w'][-1])
    top = 255 * np.asarray(power_color(len(arrays['power_levels_w']) - 1,
                                       len(arrays['power_levels_w'])))
    centres = []
    with Image.open(animate_mission(arrays, tmp_path / 'two.gif')) as image:
        for t in range(2):
            image.seek(t)
            rgb = np.asarray(image.convert('RGB'), float)
            left = rgb[:, :rgb.shape[1] // 2]  # the map; the power legend is on the right
            ys, xs = np.nonzero(np.abs(left - top).sum(axis=2) < 60)
            assert len(xs) > 20, t
            centres.append((xs.mean(), ys.mean()))
    (x0, y0), (x1, y1) = centres
    assert x1 > x0 + 50 and y1 < y0 - 50  # right and up (image rows grow downwards)


def test_uav_evaluate_animate_writes_the_first_policys_episode(tmp_path):
    """uav_evaluate --animate OUT.gif after an ordinary evaluation."""
    out = tmp_path / 'sg.gif'
    result = subprocess.run(
        [sys.executable, '-m', 'uav_bringup.uav_evaluate', '--policy', 'safe_greedy',
         '--scenario', 'convoy', '--episodes', '2', '--worlds', '2', '--animate', str(out)],
        capture_output=True, text=True, timeout=180, cwd=REPO_ROOT)
    assert result.returncode == 0, result.stderr
    with Image.open(out) as image:
        assert image.n_frames == 100
