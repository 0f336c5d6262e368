"""Property-based checks of everything that takes outside input: any value is either
accepted as something valid or refused with the error that names it, never a crash."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, example, given, settings, strategies as st

from conftest import default_values
from irst_ros.bag.errors import BagError
from irst_ros.bag.cdr import decode_joint_state
from irst_ros.core.control import ControllerConfig
from irst_ros.core.inputs import (
    StampFilter, check_input, check_joint_state, disturbance_torques)
from irst_ros.core.plant_config import PlantConfig
from irst_ros.core.safety import SafetyConfig
from irst_ros.errors import ParameterError

anything = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                     st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                     st.lists(st.floats(allow_nan=True), max_size=4))
PLANT = default_values('/irst/plant')
CONTROLLER = default_values('/irst/pitch_controller')


@given(value=st.floats(allow_nan=True, allow_infinity=True),
       bound=st.floats(min_value=1e-6, max_value=1e9))
def test_an_input_torque_is_applied_only_when_finite_and_sane(value, bound):
    reason = check_input(value, bound)
    assert (reason is None) == (math.isfinite(value) and abs(value) <= bound)


@given(names=st.lists(st.sampled_from(['azimuth', 'pitch', 'roll', 'yaw', '']), max_size=4),
       efforts=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4))
def test_a_disturbance_message_is_applied_whole_or_refused_whole(names, efforts):
    current = np.array([1.0, -2.0, 3.0])
    torques, reason = disturbance_torques(names, efforts, current, 1000.0)
    assert len(torques) == 3 and all(math.isfinite(v) for v in torques)
    valid = (set(names) <= {'azimuth', 'pitch', 'roll'} and len(set(names)) == len(names)
             == len(efforts) and all(math.isfinite(e) and abs(e) <= 1000.0 for e in efforts))
    assert (reason is None) == valid
    if valid:
        for axis, value in zip(('azimuth', 'pitch', 'roll'), torques):
            assert value == dict(zip(names, efforts)).get(axis, current[
                ('azimuth', 'pitch', 'roll').index(axis)])


@given(names=st.lists(st.sampled_from(['azimuth', 'pitch', 'roll', 'yaw', '']), max_size=4),
       position=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
       velocity=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
       axis=st.sampled_from(['azimuth', 'pitch', 'roll']))
def test_a_controller_uses_a_state_only_when_it_can(names, position, velocity, axis):
    reason = check_joint_state(names, position, velocity, axis)
    if reason is None:
        i = names.index(axis)
        assert len(position) == len(velocity) == len(names)
        assert math.isfinite(position[i]) and math.isfinite(velocity[i])


@settings(suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(key=st.sampled_from(sorted(PLANT)), value=anything)
@example(key='substeps', value=math.inf)
def test_any_plant_parameter_value_is_accepted_or_named(key, value):
    try:
        cfg = PlantConfig.from_values({**PLANT, key: value})
    except ParameterError as exc:
        assert key.split('.')[-1] in str(exc) or key.split('.')[0] in str(exc), str(exc)
    else:
        assert cfg.dt > 0 and math.isfinite(cfg.torque_limit)


@settings(suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(key=st.sampled_from(sorted(CONTROLLER)), value=anything)
@example(key='answer_readers', value=math.inf)   # an integer's inf once raised OverflowError
@example(key='answer_readers', value=-math.inf)
def test_any_controller_parameter_value_is_accepted_or_named(key, value):
    try:
        cfg = ControllerConfig.from_values({**CONTROLLER, key: value})
    except ParameterError as exc:
        assert str(exc)
    else:
        g = cfg.gains
        assert all(math.isfinite(v) for v in (g.k_v, g.kp, g.ki, g.kd, g.setpoint))


@given(values=st.fixed_dictionaries({
    'safety.command_timeout': anything, 'safety.torque': st.one_of(anything, st.sampled_from(
        ['zero', 'brake'])), 'safety.brake_gain': anything, 'safety.max_rate': anything}))
def test_safety_settings_are_accepted_or_named(values):
    try:
        cfg = SafetyConfig.from_values(values)
    except ParameterError as exc:
        assert 'safety.' in str(exc)
    else:
        assert cfg.torque in ('zero', 'brake') and cfg.brake_gain >= 0 and cfg.max_rate >= 0


@given(data=st.binary(max_size=200))
@example(data=b'\x00\x01' + bytes(14))  # found by Hypothesis: raised struct.error
@example(data=b'\x00\x01' + b'\xff' * 40)
def test_garbage_bytes_never_decode_as_a_state_by_accident(data):
    try:
        stamp, q, qd, effort = decode_joint_state(data)
    except BagError:
        return
    assert isinstance(stamp, int) and all(isinstance(v, float) for v in q + qd + effort)


@given(stamps=st.lists(st.integers(0, 10**12), min_size=1, max_size=50))
def test_the_stamp_filter_answers_each_new_stamp_once(stamps):
    f = StampFilter()
    answered = []
    for s in stamps:
        kind, dt = f.classify(s, 1e-3)
        assert dt >= 0
        if kind != StampFilter.DUPLICATE:
            answered.append(s)
    # A repeat of the stamp just answered is never answered twice in a row.
    assert all(a != b for a, b in zip(answered, answered[1:]))


ros_text = st.text(st.characters(exclude_characters='\x00', exclude_categories=('Cs',)),
                   max_size=6)   # what a ROS string holds: UTF-8, no NUL
joint_names = st.lists(ros_text, max_size=4)
doubles = st.lists(st.floats(allow_nan=False), max_size=4)


def _joint_state(stamp_ns: int, frame_id: str, names, position, velocity, effort):
    from sensor_msgs.msg import JointState
    msg = JointState(name=list(names), position=list(position), velocity=list(velocity),
                     effort=list(effort))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = frame_id
    return msg


STAMPS = st.integers(0, 2**31 * 10**9 - 1)
READERS: list = []


@settings(suppress_health_check=[HealthCheck.too_slow], deadline=None, max_examples=300)
@given(messages=st.lists(st.tuples(STAMPS, ros_text, joint_names, doubles, doubles, doubles,
                                   st.lists(st.integers(0, 2), min_size=1, max_size=3)),
                         min_size=1, max_size=4))
def test_the_fast_joint_state_readers_read_what_rclpy_wrote(messages):
    """Three readers, as in a composed process (the controllers' and the disturbance
    node's), over a sequence of messages whose layouts change or not, each message read
    by some of them, in any order, some twice: each read as rclpy serialized it (the
    kept layout and the process's last decoded message are used only where they hold)."""
    from rclpy.serialization import serialize_message
    from irst_ros.bag.cdr import JointStateReader
    READERS[:] = READERS or [JointStateReader() for _ in range(3)]   # kept across examples
    for stamp, frame_id, names, p, v, e, readers in messages:
        buf = serialize_message(_joint_state(stamp, frame_id, names, p, v, e))
        for r in readers:
            row = READERS[r].read(bytes(bytearray(buf)))   # a new bytes object, as a take's
            assert row == (stamp, tuple(names), tuple(p), tuple(v), tuple(e))


@settings(suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(stamp=STAMPS, frame_id=ros_text, names=joint_names,
       counts=st.tuples(*[st.integers(0, 4)] * 3), data=st.data())
def test_the_joint_state_writer_writes_what_rclpy_reads(stamp, frame_id, names, counts, data):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from irst_ros.bag.cdr import JointStateWriter
    arrays = [data.draw(st.lists(st.floats(allow_nan=False), min_size=n, max_size=n))
              for n in counts]
    msg = deserialize_message(
        JointStateWriter(names, frame_id=frame_id, counts=counts).encode(stamp, *arrays),
        JointState)
    assert (msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, msg.header.frame_id,
            list(msg.name)) == (stamp, frame_id, names)
    assert [list(msg.position), list(msg.velocity), list(msg.effort)] == arrays


@settings(suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(cut=st.integers(0, 200), noise=st.binary(max_size=64), at=st.integers(0, 200))
def test_garbage_for_a_joint_state_is_refused_as_such(cut, noise, at):
    """Truncated or overwritten bytes: a BagError naming it, or a message that decodes,
    never another exception; the reader keeps working after it."""
    from rclpy.serialization import serialize_message
    from irst_ros.bag.cdr import JointStateReader
    reader = JointStateReader()
    good = serialize_message(_joint_state(5, '', ['azimuth', 'pitch', 'roll'], [1.0] * 3,
                                          [2.0] * 3, [3.0] * 3))
    reader.read(good)
    for bad in (good[:cut], good[:at] + noise + good[at + len(noise):], noise):
        try:
            reader.read(bad)
        except BagError as exc:
            assert str(exc)
    assert reader.read(good).velocity == (2.0, 2.0, 2.0)


@given(value=st.floats(allow_nan=True, allow_infinity=True), stamp=STAMPS)
def test_float64_and_clock_bytes_are_rclpys(value, stamp):
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64
    from irst_ros.bag.cdr import clock_cdr, float64_cdr, read_float64
    back = deserialize_message(float64_cdr(value), Float64).data
    assert back == value or (math.isnan(back) and math.isnan(value))
    read = read_float64(serialize_message(Float64(data=value)))
    assert read == value or (math.isnan(read) and math.isnan(value))
    clock = deserialize_message(clock_cdr(stamp), Clock).clock
    assert clock.sec * 10**9 + clock.nanosec == stamp
    for bad in (b'', b'\x00\x01\x00\x00', float64_cdr(value) + b'\x00', b'\x01' * 12):
        try:
            read_float64(bad)
        except BagError:
            continue
        raise AssertionError(f'{bad!r} read as a Float64')
