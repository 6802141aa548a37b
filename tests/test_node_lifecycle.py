"""A stop (the context shut down by a signal) seen from a node's spinning threads."""
import threading

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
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
