"""Answers held until their readers have matched (irst_ros.ros.answers), over real DDS:
the writer and the reader in two participants, so they match on discovery's own time."""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from std_msgs.msg import Float64

from irst_ros.ros import qos
from irst_ros.ros.answers import HeldPublisher
from irst_ros.ros.executor import LoopExecutor
from rosutil import fresh_domain_id

pytestmark = pytest.mark.ros


@pytest.fixture
def participants():
    """Two contexts (two DDS participants) on one fresh domain, each with a node."""
    domain = fresh_domain_id()
    made = []
    for name in ('answering', 'reading'):
        context = Context()
        rclpy.init(context=context, domain_id=domain)
        node = Node(name, namespace='/irst', context=context)
        executor = LoopExecutor(context=context)
        executor.add_node(node)
        made.append((node, executor))
    try:
        yield made
    finally:
        for node, executor in made:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=node.context)


def spin_until(made, done, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < end, f'no {what} within {timeout:g} s'
        for _, executor in made:
            executor.spin_for(0.01)


def test_answers_written_before_their_reader_matched_arrive_in_order(participants):
    (writer_node, _), (reader_node, _) = participants
    held = HeldPublisher(writer_node, Float64, 'pitch/torque_cmd', qos.COMMAND, readers=1)
    msg = Float64()
    for value in (1.0, 2.0, 3.0):     # the node reuses its message, as a controller does
        msg.data = value
        held.publish(msg)
    deadline = time.monotonic() + 0.3
    spin_until(participants, lambda: time.monotonic() > deadline, 5, 'a while')
    assert held.held == 3             # no reader: the hold's timer keeps them
    got: list[float] = []
    reader_node.create_subscription(Float64, 'pitch/torque_cmd', lambda m: got.append(m.data),
                                    qos.STATE_RECORDING)
    spin_until(participants, lambda: len(got) == 3, 30, 'the held answers')
    assert got == [1.0, 2.0, 3.0] and held.held == 0
    msg.data = 4.0
    held.publish(msg)                 # open now: straight through
    spin_until(participants, lambda: len(got) == 4, 30, 'the next answer')
    assert got == [1.0, 2.0, 3.0, 4.0] and held.held == 0


def test_answers_wait_for_every_reader_the_plan_counts(participants):
    (writer_node, _), (reader_node, _) = participants
    held = HeldPublisher(writer_node, Float64, 'roll/torque_cmd', qos.COMMAND, readers=2)
    got: list[float] = []
    reader_node.create_subscription(Float64, 'roll/torque_cmd', lambda m: got.append(m.data),
                                    qos.STATE_RECORDING)
    spin_until(participants, lambda: held.publisher.get_subscription_count() == 1, 30,
               'the first reader matched')
    held.publish(Float64(data=5.0))
    deadline = time.monotonic() + 0.5
    spin_until(participants, lambda: time.monotonic() > deadline, 5, 'half a second')
    assert got == [] and held.held == 1   # one of two readers: held on
    second: list[float] = []
    writer_node.create_subscription(Float64, 'roll/torque_cmd',
                                    lambda m: second.append(m.data), qos.STATE_RECORDING)
    spin_until(participants, lambda: got == [5.0] and second == [5.0], 30,
               'the answer, to both readers')
    # None held: a plain publisher's behaviour.
    plain = HeldPublisher(writer_node, Float64, 'azimuth/torque_cmd', qos.COMMAND, readers=0)
    plain.publish(Float64(data=1.0))
    assert plain.held == 0


def test_an_answer_a_late_reader_missed_is_sent_again_when_its_state_comes_again(
        participants):
    """A reader outside the count (an echo started first) fills it; the plant's reader
    matches after the answer left. When the state comes again the answer goes again,
    once; and no more after the start-up's YOUNG_ANSWERS."""
    from irst_ros.ros.answers import YOUNG_ANSWERS
    (writer_node, _), (reader_node, _) = participants
    held = HeldPublisher(writer_node, Float64, 'pitch/torque_cmd', qos.COMMAND, readers=1)
    echo: list[float] = []
    reader_node.create_subscription(Float64, 'pitch/torque_cmd', lambda m: echo.append(m.data),
                                    qos.STATE_RECORDING)
    held.publish(Float64(data=1.5))
    spin_until(participants, lambda: echo == [1.5], 30, 'the answer, to the echo')
    assert not held.resend_if_joined()          # nobody new: nothing sent again
    plant: list[float] = []
    reader_node.create_subscription(Float64, 'pitch/torque_cmd',
                                    lambda m: plant.append(m.data), qos.STATE_RECORDING)
    spin_until(participants, lambda: held.publisher.get_subscription_count() == 2, 30,
               "the plant's reader matched")
    assert plant == [] and held.resend_if_joined()
    spin_until(participants, lambda: plant == [1.5], 30, 'the answer sent again')
    assert not held.resend_if_joined()          # once
    for k in range(YOUNG_ANSWERS):
        held.publish(Float64(data=float(k)))
    reader_node.create_subscription(Float64, 'pitch/torque_cmd', lambda m: None,
                                    qos.STATE_RECORDING)
    spin_until(participants, lambda: held.publisher.get_subscription_count() == 3, 30,
               'a third reader matched')
    assert not held.resend_if_joined()          # past the start-up: never again


def test_a_controller_sends_its_answer_again_to_a_reader_that_matched_late(harness):
    """A controller process, an echo of its topic already there (it fills
    answer_readers = 1): the state it answered comes again once a second reader (the
    plant's, say) has matched, and that reader gets the answer, once."""
    from sensor_msgs.msg import JointState
    echo: list[float] = []
    echo_sub = harness.node.create_subscription(
        Float64, 'pitch/torque_cmd', lambda m: echo.append(m.data), qos.STATE_RECORDING)
    states = harness.node.create_publisher(JointState, 'joint_states', qos.STATE)
    harness.start('controller', {'axis': 'pitch', 'k_v': 0.2, 'answer_readers': 1},
                  name='pitch_controller')
    harness.spin_until(lambda: echo_sub.get_publisher_count() == 1
                       and states.get_subscription_count() == 1, 60, 'the controller')
    state = JointState(name=['azimuth', 'pitch', 'roll'], position=[0.0, 0.01, 0.0],
                       velocity=[0.0, 0.5, 0.0], effort=[0.0, 0.0, 0.0])
    state.header.stamp.sec = 1
    states.publish(state)
    harness.spin_until(lambda: len(echo) == 1, 30, 'the answer, to the echo')
    assert abs(echo[0]) == pytest.approx(0.2 * 0.5)   # k_v q'
    late: list[float] = []
    late_sub = harness.node.create_subscription(
        Float64, 'pitch/torque_cmd', lambda m: late.append(m.data), qos.STATE_RECORDING)
    harness.spin_until(lambda: late_sub.get_publisher_count() == 1, 30, 'the late reader')
    resend = harness.node.create_timer(0.1, lambda: states.publish(state))  # as the plant
    harness.spin_until(lambda: late, 30, 'the answer sent again')
    resend.cancel()
    deadline = time.monotonic() + 0.5
    harness.spin_until(lambda: time.monotonic() > deadline, 5, 'half a second')
    assert late == echo[:1] and len(late) == 1
