"""
Shared fixtures: an isolated ROS domain per test, real node processes, a test node.

Tests that need the graph start real processes with the venv's interpreter on a
``ROS_DOMAIN_ID`` reserved for that test alone (``domain_coordinator``, the reservation
ROS's own launch_testing uses) and with localhost-only discovery, so test runs side by side
never see each other's topics. Every process started here is stopped at teardown, its
whole process group, and its output is shown when a test fails; one the test kills (or
teardown has to) leaves no Fast DDS shared memory behind (``ProcessGroup.kill``, the
launcher's ``uav_common.fastdds_shm`` check).
"""

import os
import signal
import subprocess
import sys
import time

import domain_coordinator
from helpers import ros_environment
import pytest
from uav_common import fastdds_shm
from workspace import REPO_ROOT

GRAPH_FIXTURES = {'ros_domain', 'processes', 'ros_node'}


def pytest_collection_modifyitems(items):
    """
    Mark every test ``graph``, ``slow`` or ``unit``.

    ``graph`` if it uses a graph fixture (or is marked so: a module-scoped fixture that flies
    a mission), ``slow`` if it or its module says so, ``unit`` otherwise: ``-m unit``
    selects the quick pure tests, and no test goes unmarked.
    """
    for item in items:
        if GRAPH_FIXTURES & set(getattr(item, 'fixturenames', ())):
            item.add_marker(pytest.mark.graph)
        elif not (item.get_closest_marker('graph') or item.get_closest_marker('slow')):
            item.add_marker(pytest.mark.unit)


@pytest.fixture(params=['numpy', 'numba'])
def world_backend(request, monkeypatch):
    """
    Run the test on each world backend: the numpy reference, then the compiled kernel.

    Every RelayWorld made without a ``kernel`` argument takes ``$UAV_WORLD_KERNEL``.
    """
    monkeypatch.setenv('UAV_WORLD_KERNEL', request.param)
    return request.param


@pytest.fixture
def ros_domain():
    """Reserve a ROS_DOMAIN_ID in [1, 100] for this test; yields the id."""
    with domain_coordinator.domain_id() as domain_id:
        yield domain_id


class ProcessGroup:
    """Processes started for one test, each in its own session, stopped together."""

    def __init__(self, log_dir):
        self._log_dir = log_dir
        self.processes = []

    def start(self, args, domain_id, name, **env_overrides):
        """Start ``args`` on ``domain_id``; stdout and stderr go to ``<name>.log``."""
        log_path = self._log_dir / f'{name}.log'
        log = open(log_path, 'wb')
        process = subprocess.Popen(
            [str(a) for a in args], env=ros_environment(domain_id, **env_overrides),
            stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True, cwd=REPO_ROOT)
        process.log_path = log_path
        self.processes.append(process)
        return process

    def python(self, script, *args, domain_id, name):
        """Start a Python script of this repo with the venv's interpreter."""
        return self.start([sys.executable, REPO_ROOT / script, *args], domain_id, name)

    def kill(self, process, timeout=10.0):
        """
        SIGKILL ``process``'s group; remove the Fast DDS segment it leaves; return its name.

        A killed node cannot destroy its shared-memory segment (0.5 MB of /dev/shm, kept
        for good): it is read from ``/proc`` first and removed once the process is gone,
        if nobody holds its lock.
        """
        owned = fastdds_shm.owned_segments(process.pid) if process.poll() is None else set()
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout)
        for name in owned:
            fastdds_shm.remove_left_behind(name)
        return owned

    def stop(self, timeout=60.0):
        """SIGINT every group, then SIGKILL what is left after ``timeout`` seconds."""
        for process in self.processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout
        for process in self.processes:
            try:
                process.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.kill(process)

    def logs(self):
        """Return the output of every process, for a failure report."""
        return '\n'.join(f'--- {p.log_path.name} (rc={p.returncode})\n'
                         f'{p.log_path.read_text(errors="replace")}' for p in self.processes)


@pytest.fixture
def processes(tmp_path, request):
    """Start real processes for this test; all are stopped (and shown on failure) after."""
    group = ProcessGroup(tmp_path)
    yield group
    group.stop()
    report = getattr(request.node, 'rep_call', None)
    if report is not None and report.failed:
        print(group.logs())


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    """Keep each phase's report on the test item, so fixtures can see a failure."""
    outcome = yield
    report = outcome.get_result()
    setattr(item, f'rep_{report.when}', report)


@pytest.fixture
def ros_node(ros_domain):
    """Return a factory of rclpy nodes of this test process, on the test's domain."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    executor = SingleThreadedExecutor(context=context)
    nodes = []

    def make(name):
        node = rclpy.create_node(name, context=context)
        executor.add_node(node)
        nodes.append(node)
        return node

    make.executor = executor
    yield make
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    rclpy.try_shutdown(context=context)
