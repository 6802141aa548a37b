"""A stop (the context shut down by a signal) seen from a node's spinning threads."""
import functools
import gc
import os
import subprocess
import sys
import threading

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from uav_common.node_lifecycle import executor_for
from uav_trainer import trainer_node


class CaughtBetweenWaits:
    """
    An executor caught where a signal's shutdown finds the trainer's receiver.

    That is about to build its next wait set: rclpy raises an RCLError for the dead context.
    """

    def __init__(self, real):
        self.real = real

    def spin(self):
        self.real.spin_once(timeout_sec=0.0)


@pytest.fixture
def node_and_executor():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=0)
    node = rclpy.create_node('lifecycle_probe', context=context,
                             enable_rosout=False, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, executor, context
    executor.shutdown(timeout_sec=0.1)
    node.destroy_node()
    if context.ok():
        rclpy.shutdown(context=context)


def run_in_thread(target, *args):
    """Run ``target(*args)`` in a thread as the trainer does; return what it raised."""
    raised = []

    def body():
        try:
            target(*args)
        except BaseException as error:  # noqa: B902
            raised.append(error)

    thread = threading.Thread(target=body)
    thread.start()
    thread.join(timeout=10.0)
    assert not thread.is_alive()
    return raised


def test_receiver_thread_takes_a_shutdown_between_waits_as_a_stop(node_and_executor):
    node, executor, context = node_and_executor
    rclpy.shutdown(context=context)
    probe = CaughtBetweenWaits(executor)
    # Without the stop check this is the error the fresh-clone CI run logged as a traceback.
    with pytest.raises(Exception, match='context is not valid'):
        probe.spin()
    assert run_in_thread(trainer_node.spin, probe, node) == []


def test_receiver_thread_raises_errors_that_are_not_a_stop(node_and_executor):
    node, _, _ = node_and_executor

    class Broken:

        def spin(self):
            raise RuntimeError('a callback failed')

    raised = run_in_thread(trainer_node.spin, Broken(), node)
    assert [str(error) for error in raised] == ['a callback failed']


STOPPED_WHILE_BUILT = """
import sys
import rclpy
from rclpy.node import Node
from uav_common.node_lifecycle import start_node

class Stopped(Node):
    def __init__(self):
        super().__init__('stopped_probe')
        rclpy.shutdown()  # what rclpy's SIGTERM handler does while the node is being built
        self.create_publisher(__import__('std_msgs.msg').msg.String, 'x', 1)

class Broken(Node):
    def __init__(self):
        super().__init__('broken_probe')
        raise RuntimeError('a bug in the constructor')

start_node({cls}, 'probe', args=['probe', '--ros-args', '-r', '__ns:=/{cls}'])
print('not reached')
"""


@pytest.mark.parametrize('cls, status, text', [('Stopped', 0, ''),
                                               ('Broken', 1, 'a bug in the constructor')])
def test_a_stop_while_a_node_is_built_is_quiet_a_bug_is_not(cls, status, text):
    """start_node: a context shut down mid-construction exits 0 without a traceback."""
    env = dict(os.environ, ROS_DOMAIN_ID='0', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run([sys.executable, '-c', STOPPED_WHILE_BUILT.format(cls=cls)],
                            capture_output=True, text=True, timeout=120, env=env)
    assert result.returncode == status, result.stderr
    assert 'not reached' not in result.stdout
    assert ('Traceback' in result.stderr) == (status != 0) and text in result.stderr


@pytest.mark.parametrize('executor_class', [SingleThreadedExecutor, EventsExecutor])
def test_a_stop_before_the_executor_gives_none_quietly(executor_class, capfd):
    """
    A stop between start_node and the executor is a stop, with nothing on stderr.

    Building an executor on the shut-down context raises; the half-built one's __del__
    would then print an ignored AttributeError with a traceback (rclpy 7.1.6), which
    tests/test_faults.py's stop test once found in the monitor's log.
    """
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=0)
    node = rclpy.create_node('lifecycle_probe', context=context,
                             enable_rosout=False, start_parameter_services=False)
    rclpy.shutdown(context=context)  # what a SIGTERM's handler does
    seen = []
    hook, sys.unraisablehook = sys.unraisablehook, seen.append
    try:
        assert executor_for(node, functools.partial(executor_class, context=context)) is None
        gc.collect()
    finally:
        sys.unraisablehook = hook
    node.destroy_node()
    assert seen == []
    assert 'Traceback' not in capfd.readouterr().err


def test_an_executor_for_a_live_node_spins_it():
    """Without a stop, executor_for returns the executor with the node in it."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=0)
    node = rclpy.create_node('lifecycle_probe', context=context,
                             enable_rosout=False, start_parameter_services=False)
    try:
        executor = executor_for(node, functools.partial(SingleThreadedExecutor,
                                                        context=context))
        assert node in executor.get_nodes()
        executor.shutdown(timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
