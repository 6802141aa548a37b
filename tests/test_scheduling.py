"""The nodes' scheduling policy (swarm.scheduling): every thread, set and kept."""

import os
import sys
import threading
import time

from helpers import REPO_ROOT, thread_policies
import pytest
from uav_common import scheduling
from uav_common.params import ConfigError
from uav_common.swarm_config import load_swarm_config

WORLD_YAML = REPO_ROOT / 'ros_ws' / 'src' / 'uav_relay_sim' / 'config' / 'world.yaml'


@pytest.fixture
def restored():
    """Yield this process's policy; put every thread back under it after the test."""
    original = scheduling.current()
    yield original
    scheduling.apply(original if original in scheduling.POLICIES else 'normal')


def test_apply_sets_every_thread_and_the_ones_started_after(restored):
    """A thread already running and one started later both run under the policy."""
    release = threading.Event()
    before = threading.Thread(target=release.wait)
    before.start()
    try:
        assert scheduling.apply('batch') >= 2
        later = []
        after = threading.Thread(target=lambda: later.append(scheduling.current()))
        after.start()
        after.join()
        assert scheduling.current(before.native_id) == 'batch'
        assert scheduling.current() == 'batch' and later == ['batch']
        assert set(thread_policies(os.getpid()).values()) == {'batch'}
        assert scheduling.apply('inherit') == 0  # leaves them as they are
        assert set(thread_policies(os.getpid()).values()) == {'batch'}
        scheduling.apply('normal')
        assert set(thread_policies(os.getpid()).values()) == {'normal'}
    finally:
        release.set()
        before.join()


def test_an_unknown_policy_is_named():
    """A typo is an error naming it, in the module and in the swarm section."""
    with pytest.raises(ValueError, match="'fifo'"):
        scheduling.apply('fifo')
    with pytest.raises(ConfigError, match='swarm.scheduling: must be one of'):
        load_swarm_config({'scheduling': 'fifo'})
    assert load_swarm_config({}).scheduling == 'inherit'


def test_a_refused_policy_is_a_warning_and_the_node_flies_on(restored, monkeypatch):
    """A sandbox that refuses the call: the node logs it and runs under the default."""
    warnings = []

    class Logger:

        warning = staticmethod(warnings.append)

    class Node:

        @staticmethod
        def get_logger():
            return Logger

    def refuse(*args):
        raise PermissionError(1, 'Operation not permitted')

    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    assert scheduling.apply_to_node(Node, 'batch') == restored  # nothing was changed
    assert len(warnings) == 1 and "swarm.scheduling 'batch' refused" in warnings[0]
    assert 'Operation not permitted' in warnings[0]


def wait_ready(process, timeout=60.0):
    """Wait for an agent's ready line; return it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in process.log_path.read_text(errors='replace').splitlines():
            if 'agent 0 ready' in line:
                return line
        assert process.poll() is None, process.log_path.read_text(errors='replace')
        time.sleep(0.2)
    raise AssertionError(f'no ready line in {process.log_path}')


@pytest.mark.parametrize('setting, launched_under, expected', [
    (None, 'batch', 'batch'),  # the default, 'inherit': a policy set from outside stays
    ('normal', 'batch', 'normal'),  # 'normal' replaces it
    ('batch', None, 'batch')])
def test_an_agent_node_runs_every_thread_under_its_policy(processes, ros_domain, setting,
                                                          launched_under, expected):
    """Every thread of an agent, Fast DDS's too, runs under the policy chosen."""
    overrides = [] if setting is None else ['-p', f'swarm.scheduling:={setting}']
    launcher = ['chrt', '--batch', '0'] if launched_under == 'batch' else []
    agent = processes.start([*launcher, sys.executable, '-m', 'uav_agent.agent_node',
                             '--ros-args', '-r', '__ns:=/uav_0', '--params-file', WORLD_YAML,
                             '-p', 'agent_id:=0', '-p', 'mode:=execute', *overrides],
                            ros_domain, 'agent')
    assert line_ends(wait_ready(agent), f'scheduling {expected}')
    policies = thread_policies(agent.pid)
    assert len(policies) > 3  # the interpreter's and Fast DDS's threads
    assert set(policies.values()) == {expected}, policies


def line_ends(line, text):
    """Return True if log line ``line`` ends with ``text``."""
    return line.rstrip().endswith(text)
