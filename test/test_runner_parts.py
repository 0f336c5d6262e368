"""The runner in parts (issue 17): the supervisor's fault rules and stop order, and the
settling waits ending on what the followers say, checked without processes."""

from __future__ import annotations

from pathlib import Path

import pytest

from irst_ros.core.monitor_status import MonitorStatus
from irst_ros.core.plant_status import PlantStatus
from irst_ros.runner import NodeDied, Supervisor, settle
from irst_ros.scenario import Scenario, plan


class FakeProcess:
    def __init__(self, label: str, code: int | None = None) -> None:
        self.label, self.pid, self.code = label, 1000 + len(label), code
        self.stopped_at: int | None = None

    def poll(self) -> int | None:
        return self.code

    def output(self) -> str:
        return 'starting\nTraceback ...\nValueError: a gain that raises in the law\n'


def supervisor_of(layout: str, codes: dict[str, int]) -> tuple[Supervisor, list[str]]:
    stack = plan(Scenario.load('case2'), bag=Path('unused'), layout=layout)
    sup = Supervisor(stack, Path('unused'), {})
    stopped: list[str] = []
    for label in sup.holds:
        proc = FakeProcess(label, codes.get(label))
        proc.stop = lambda proc=proc: stopped.append(proc.label)   # type: ignore[method-assign]
        sup.procs.append(proc)   # type: ignore[arg-type]
    return sup, stopped


def test_a_process_that_dies_is_named_with_every_node_it_held():
    sup, _ = supervisor_of('composed', {})
    assert not sup.finished()
    loop = next(label for label, nodes in sup.holds.items() if 'plant' in nodes)
    sup.procs[[p.label for p in sup.procs].index(loop)].code = 1   # type: ignore[attr-defined]
    with pytest.raises(NodeDied) as died:
        sup.finished()
    message = str(died.value)
    for node in ('plant', 'pitch_controller', 'roll_controller'):
        assert node in message
    assert 'status 1' in message and 'a gain that raises in the law' in message


def test_separate_layout_names_the_one_node_and_the_plant_ending_is_the_finish():
    sup, stopped = supervisor_of('separate', {'roll_controller': -9})
    with pytest.raises(NodeDied, match=r'^node roll_controller \(pid \d+\) exited with '
                                       r'status -9'):
        sup.finished()
    sup, stopped = supervisor_of('separate', {'plant': 0})
    assert sup.finished()
    sup.stop()
    assert stopped[0] == 'plant' and stopped[-1] == 'recorder'   # nothing new; keep it all
    assert sup.runs('stability_monitor') and not sup.runs('viewer')


class FakeFollower:
    """Answers spin_until from a script of statuses (the monitor's or the plant's), one
    per spin; the plant has finished unless the script says when."""

    def __init__(self, statuses: list, eigen: int, last: int) -> None:
        self.statuses, self.eigen, self.last = statuses, [None] * eigen, last
        self.status = MonitorStatus()
        scripted = any(isinstance(s, PlantStatus) for s in statuses)
        self.plant = PlantStatus(finished=not scripted)
        self.states: list[bytes] = []
        self.spins = 0

    def last_stamp_ns(self) -> int:
        return self.last

    def spin_until(self, done, timeout_s: float) -> bool:
        while not done() and self.statuses:
            status = self.statuses.pop(0)
            if isinstance(status, PlantStatus):
                self.plant = status
            else:
                self.status = status
            self.spins += 1
        return done()


def test_settle_waits_for_the_last_state_and_every_eigenvalue_message(tmp_path):
    sup, _ = supervisor_of('composed', {})
    stack = sup.stack
    behind = MonitorStatus(stamp_ns=900, published=9)
    caught_up_but_eigen_in_flight = MonitorStatus(stamp_ns=1000, published=11)
    done = MonitorStatus(stamp_ns=1000, published=10)
    follower = FakeFollower([behind, caught_up_but_eigen_in_flight, done], eigen=10, last=1000)
    settle(sup, follower, tmp_path / 'no_bag', stack)   # type: ignore[arg-type]
    assert follower.status is done and follower.spins == 3


def test_settle_first_waits_for_the_plants_last_status():
    sup, _ = supervisor_of('composed', {})
    running, finished = PlantStatus(step=99), PlantStatus(step=100, finished=True)
    done = MonitorStatus(stamp_ns=1000, published=0)
    follower = FakeFollower([running, finished, done], eigen=0, last=1000)
    settle(sup, follower, Path('no_bag'), sup.stack)   # type: ignore[arg-type]
    assert follower.plant is finished and follower.status is done and follower.spins == 3


def test_a_run_goes_on_the_environments_domain_else_a_random_one(monkeypatch):
    from irst_ros.errors import IrstError
    from irst_ros.procs import nth_domain_id, pick_domain_id
    monkeypatch.setenv('ROS_DOMAIN_ID', '42')
    assert pick_domain_id() == 42
    monkeypatch.setenv('ROS_DOMAIN_ID', '0')
    assert pick_domain_id() == 0 and nth_domain_id(0, 0) == 0
    for bad, match in (('seven', 'not a whole number'), ('250', 'outside 0..101')):
        monkeypatch.setenv('ROS_DOMAIN_ID', bad)
        with pytest.raises(IrstError, match=match):
            pick_domain_id()
    monkeypatch.delenv('ROS_DOMAIN_ID')
    assert all(1 <= pick_domain_id() <= 100 for _ in range(50))
    # A scenario's later runs go on the next domains, wrapping inside 1..100.
    assert [nth_domain_id(99, n) for n in range(4)] == [99, 100, 1, 2]


def test_a_refused_parameter_type_says_how_to_write_it():
    from rclpy.exceptions import InvalidParameterTypeException
    from rclpy.parameter import Parameter

    from irst_ros.errors import IrstError
    from irst_ros.ros.runtime import startup_message

    def refused(value, expected):
        return startup_message(InvalidParameterTypeException(
            Parameter('rate_hz', value=value), expected))
    assert refused(250, Parameter.Type.DOUBLE).endswith('write it with a decimal point (250.0)')
    assert refused('fast', Parameter.Type.DOUBLE).endswith(
        'give it as a double (--help lists every parameter and its type)')
    assert refused(1.5, Parameter.Type.STRING_ARRAY).endswith('give it as a string array '
                                                              '(--help lists every parameter '
                                                              'and its type)')
    assert startup_message(IrstError('as it was')) == 'as it was'
