"""How the launcher starts node processes: forked from itself, or a fresh interpreter."""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from uav_bringup.node_spawn import spawn_exec, spawn_fork, stop_signals_held

from workspace import REPO_ROOT


@pytest.fixture
def environment():
    """Return the environment a node gets: the test's, a variable more, tests/ importable."""
    path = os.pathsep.join([str(REPO_ROOT / 'tests'), os.environ.get('PYTHONPATH', '')])
    return dict(os.environ, SPAWN_PROBE='seen', PYTHONPATH=path)


@pytest.mark.parametrize('spawn', [spawn_fork, spawn_exec])
def test_a_node_gets_its_arguments_environment_session_and_log(spawn, environment, tmp_path):
    """Both ways: argv after --ros-args, the env given, a session of its own, one log."""
    sys.path.insert(0, str(REPO_ROOT / 'tests'))
    log_path = tmp_path / 'node.log'
    with open(log_path, 'wb') as log:
        node = spawn('probe', 'spawn_probe', ['-p', 'x:=1', '3'], environment, log, False)
        assert node.wait(30) == 3 and node.poll() == 3
    text = log_path.read_text()
    assert "'--ros-args', '-p', 'x:=1', '3']" in text
    assert 'env seen' in text and 'to stderr' in text
    sid = int(text.split(' sid ')[1].split()[0])
    assert sid != os.getsid(0) and sid == node.pid  # its own session, its own group
    assert 'PYTHONPATH' in environment  # nothing of the launcher's was changed
    assert os.environ.get('SPAWN_PROBE') is None


def test_a_stop_signal_held_arrives_when_the_block_ends():
    """stop_signals_held: a SIGTERM inside the block runs its handler at the block's end."""
    def stop(signum, frame):
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGTERM, stop)
    reached = False
    try:
        with pytest.raises(KeyboardInterrupt):
            with stop_signals_held():
                # To this thread: a signal sent to the process would go to any other thread
                # of pytest's that does not block it (the launcher has no other thread).
                signal.pthread_kill(threading.get_ident(), signal.SIGTERM)
                time.sleep(0.05)
                reached = True  # not interrupted inside the block
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert reached


@pytest.mark.parametrize('spawn', [spawn_fork, spawn_exec])
def test_a_node_started_while_the_stop_signals_are_held_takes_them(
        spawn, environment, tmp_path):
    """Started inside stop_signals_held, as the launcher does, a node blocks none of them."""
    sys.path.insert(0, str(REPO_ROOT / 'tests'))
    log_path = tmp_path / 'node.log'
    with open(log_path, 'wb') as log:
        with stop_signals_held():
            node = spawn('probe', 'spawn_probe', ['mask'], environment, log, False)
        assert node.wait(30) == 0, log_path.read_text()
    assert 'blocked []' in log_path.read_text()


def test_a_forked_node_that_raises_exits_1_with_its_traceback_in_its_log(
        environment, tmp_path):
    """A bug in a forked node: status 1, the traceback in its log, the launcher unharmed."""
    sys.path.insert(0, str(REPO_ROOT / 'tests'))
    log_path = tmp_path / 'node.log'
    with open(log_path, 'wb') as log:
        node = spawn_fork('probe', 'spawn_probe', ['raise'], environment, log, False)
        assert node.wait(30) == 1
    assert 'RuntimeError: a bug in the node' in log_path.read_text()


def test_a_forked_node_is_signalled_and_waited_like_a_popen(environment, tmp_path):
    """SIGTERM to its group ends it (status -15); wait() times out like Popen.wait."""
    sys.path.insert(0, str(REPO_ROOT / 'tests'))
    with open(tmp_path / 'node.log', 'wb') as log:
        node = spawn_fork('probe_sleep', 'spawn_probe', ['sleep'], environment, log, False)
        with pytest.raises(subprocess.TimeoutExpired):
            node.wait(0.5)
        assert open(f'/proc/{node.pid}/comm').read().strip() == 'probe_sleep'  # ps, top
        os.killpg(node.pid, signal.SIGTERM)
        assert node.wait(30) == -signal.SIGTERM


def test_figures_drawn_in_the_background_are_waited_for_or_stopped(monkeypatch, tmp_path):
    """The launcher's Plotter: close() waits for a drawing child; after a stop, ends it."""
    import uav_bringup.plotter as launcher
    monkeypatch.setattr(launcher, 'draw_plots', lambda run_dir: time.sleep(60))
    plotter = launcher.Plotter()
    plotter.draw(tmp_path, background=True)
    child = plotter.children[0].pid
    assert os.path.exists(f'/proc/{child}')
    start = time.monotonic()
    plotter.close(finished=False)
    assert time.monotonic() - start < 10 and not os.path.exists(f'/proc/{child}')
    monkeypatch.setattr(launcher, 'draw_plots',
                        lambda run_dir: (run_dir / 'drawn').write_text('figures'))
    plotter.draw(tmp_path, background=True)
    plotter.close()
    assert (tmp_path / 'drawn').read_text() == 'figures' and plotter.children == []


def test_the_drawing_child_draws_every_later_mission_then_ends(monkeypatch, tmp_path):
    """Once started, the drawing child (matplotlib imported) draws the next missions too."""
    import uav_bringup.plotter as launcher
    monkeypatch.setattr(launcher, 'draw_plots',
                        lambda run_dir: (run_dir / 'drawn_by').write_text(str(os.getpid())))
    plotter = launcher.Plotter()
    folders = [tmp_path / name for name in ('first', 'second\nline', 'third')]
    for folder in folders:
        folder.mkdir()
    plotter.draw(folders[0], background=True)
    for folder in folders[1:]:
        plotter.draw(folder)  # not asked for the background: the child is there, it draws
    child = plotter.children[0].pid
    start = time.monotonic()
    plotter.close()  # ends the requests: the child exits when they are drawn
    assert time.monotonic() - start < 30
    assert [(f / 'drawn_by').read_text() for f in folders] == [str(child)] * 3
    assert child != os.getpid() and not os.path.exists(f'/proc/{child}')


def test_a_dead_drawing_child_leaves_the_drawing_to_the_launcher(monkeypatch, tmp_path):
    """A drawing child that died (a bug in a figure): later missions are drawn here."""
    import uav_bringup.plotter as launcher
    launcher_pid = os.getpid()

    def draw(run_dir):
        if os.getpid() != launcher_pid:
            raise RuntimeError('a figure failed')  # the child prints it and exits 1
        (run_dir / 'drawn_by').write_text(str(os.getpid()))
    monkeypatch.setattr(launcher, 'draw_plots', draw)
    plotter = launcher.Plotter()
    plotter.draw(tmp_path, background=True)
    child = plotter.children[0]
    assert child.wait(30) == 1
    plotter.draw(tmp_path)
    plotter.close()
    assert (tmp_path / 'drawn_by').read_text() == str(launcher_pid)


@pytest.mark.parametrize('spawn', ['fork', 'exec'])
def test_a_node_that_does_not_stop_prints_its_stacks_before_it_is_killed(
        spawn, monkeypatch, environment, tmp_path, capsys):
    """The launcher's stop: SIGTERM, then the node's stacks to its log, then SIGKILL."""
    import uav_bringup.supervisor as launcher
    sys.path.insert(0, str(REPO_ROOT / 'tests'))
    monkeypatch.setattr(launcher, 'STOP_TIMEOUT_S', 1.0)
    swarm = launcher.Swarm(tmp_path, environment, spawn)
    swarm.start('probe', 'spawn_probe', ['stuck'])
    log = tmp_path / 'logs' / 'probe.log'
    deadline = time.monotonic() + 30
    while 'stuck' not in log.read_text().split() and time.monotonic() < deadline:
        time.sleep(0.05)  # SIGTERM is ignored from here on
    swarm.stop()
    assert swarm.exits == {'probe': -signal.SIGKILL}
    assert 'probe did not stop within 1 s of SIGTERM' in capsys.readouterr().err
    text = log.read_text()
    assert 'most recent call first' in text and 'stuck_on_the_way_out' in text, text


def test_a_node_whose_teardown_hangs_ends_itself_and_is_named(
        monkeypatch, environment, tmp_path, capsys):
    """stop_node's watchdog: the node exits 1 with its stacks; the launcher names it."""
    import uav_bringup.supervisor as launcher
    sys.path.insert(0, str(REPO_ROOT / 'tests'))
    swarm = launcher.Swarm(tmp_path, environment)
    process = swarm.start('probe', 'spawn_probe', ['stuck_teardown'])
    assert process.wait(30) == 1  # by itself, after its 1 s limit (the launcher's is 30 s)
    swarm.stop()
    assert swarm.exits == {'probe': 1} and swarm.teardown_hung == ['probe']
    assert 'probe ended itself (exit 1) after its DDS teardown hung' in capsys.readouterr().err
    text = (tmp_path / 'logs' / 'probe.log').read_text()
    assert 'Timeout (0:00:01)!' in text and 'stuck_on_the_way_out' in text, text


def test_a_node_that_exits_1_otherwise_is_not_called_hung(environment, tmp_path):
    """Exit 1 without the watchdog's stacks in stop_node: a failure, not a hung teardown."""
    import uav_bringup.supervisor as launcher
    sys.path.insert(0, str(REPO_ROOT / 'tests'))
    swarm = launcher.Swarm(tmp_path, environment)
    swarm.start('probe', 'spawn_probe', ['1']).wait(30)
    swarm.stop()
    assert swarm.exits == {'probe': 1} and swarm.teardown_hung == []


@pytest.mark.parametrize('last, finished', [('stuck_teardown', True), ('1', False)])
def test_a_simulator_whose_teardown_hung_has_finished_its_mission(
        last, finished, environment, tmp_path):
    """The launcher's watch: the sim's hung teardown (exit 1) ends the mission; a failure fails."""
    import uav_bringup.supervisor as launcher
    sys.path.insert(0, str(REPO_ROOT / 'tests'))
    swarm = launcher.Swarm(tmp_path, environment)
    nodes = {'sim': ('spawn_probe', [last])}
    swarm.start('sim', *nodes['sim'])
    try:
        if finished:
            assert launcher.watch(swarm, nodes, respawn=0) == {}
        else:
            with pytest.raises(launcher.RunFailed, match='sim exited with status 1'):
                launcher.watch(swarm, nodes, respawn=0)
    finally:
        swarm.stop()
    assert swarm.exits == {'sim': 1}
    assert swarm.teardown_hung == (['sim'] if finished else [])
