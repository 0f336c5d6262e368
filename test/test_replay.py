"""Replay across processes: timing at rate 1 and 10, /clock following the bag, filters."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

from irst_ros.bag.qos import profile
from irst_ros.bag.writer import BagWriter

pytestmark = [pytest.mark.ros, pytest.mark.slow]

QOS = [profile(depth=1, durability='transient_local')]
READ = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.TRANSIENT_LOCAL)


def make_bag(path, n=400, period_ns=5_000_000):
    """n Float64 on /irst/x every 5 ms of bag time, and a distractor topic."""
    with BagWriter(path) as bag:
        bag.add_topic('/irst/x', 'std_msgs/msg/Float64', QOS)
        bag.add_topic('/irst/y', 'std_msgs/msg/Float64', QOS)
        for k in range(n):
            t = 5_000_000_000 + k * period_ns
            bag.write('/irst/x', serialize_message(Float64(data=float(k))), t)
            if k % 10 == 0:
                bag.write('/irst/y', serialize_message(Float64(data=-1.0)), t)


@pytest.mark.parametrize('rate', [1.0, 10.0])
def test_replay_keeps_the_bag_timing_scaled_by_rate(harness, tmp_path, rate):
    make_bag(tmp_path / 'bag')
    got, arrivals, clocks = [], [], []

    def on_x(m, info):
        # DDS's own receive time: the harness's Python pace stays out of the measurement.
        got.append(m.data)
        arrivals.append(info['received_timestamp'])
    harness.node.create_subscription(Float64, 'x', on_x, READ)
    harness.node.create_subscription(
        Clock, '/clock', lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
    harness.spin_for(1.0)
    harness.start('replay', {'bag': str(tmp_path / 'bag'), 'rate': rate,
                             'topics': ['/irst/x'], 'wait_for_subscribers': 1})
    harness.spin_until(lambda: len(got) == 400 and harness.procs[0].poll() == 0, 60,
                       'the replay to finish')
    assert got == [float(k) for k in range(400)]           # all, in order, once
    span = (arrivals[-1] - arrivals[0]) * 1e-9
    assert span == pytest.approx(1.995 / rate, rel=0.15)    # bag span 1.995 s
    gaps = np.diff(arrivals) * 1e-9
    if rate == 1.0:
        assert abs(np.median(gaps) - 5e-3) < 0.5e-3           # stated bound: 0.5 ms
    assert clocks and clocks[-1] == 5_000_000_000 + 399 * 5_000_000
    assert np.all(np.diff(clocks) >= 0)


def test_replay_window_and_remap(harness, tmp_path):
    make_bag(tmp_path / 'bag')
    got = []
    harness.node.create_subscription(Float64, 'renamed', lambda m: got.append(m.data), READ)
    harness.spin_for(1.0)
    harness.start('replay', {'bag': str(tmp_path / 'bag'), 'rate': 5.0, 'start_offset': 1.0,
                             'duration': 0.5, 'topics': ['/irst/x'],
                             'remap': ['/irst/x:=/irst/renamed'], 'wait_for_subscribers': 1})
    harness.spin_until(lambda: harness.procs[0].poll() == 0, 60, 'the replay to finish')
    harness.spin_for(0.3)
    assert got[0] == 200.0 and got[-1] == 300.0 and len(got) == 101


def test_replay_loops(harness, tmp_path):
    make_bag(tmp_path / 'bag', n=50)
    got = []
    harness.node.create_subscription(Float64, 'x', lambda m: got.append(m.data), READ)
    harness.spin_for(1.0)
    harness.start('replay', {'bag': str(tmp_path / 'bag'), 'rate': 5.0, 'loop': True,
                             'topics': ['/irst/x'], 'wait_for_subscribers': 1})
    harness.spin_until(lambda: len(got) >= 120, 60, 'more than two passes')
    assert got[:50] == got[50:100] == [float(k) for k in range(50)]
