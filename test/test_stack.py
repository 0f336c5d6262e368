"""The whole stack through the ``irst`` command, as a user runs it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from irst_ros.bag.reader import info, iter_raw, read_joint_states
from irst_ros.procs import ros_env
from irst_ros.scenario import Scenario, available

from rosutil import executables, fresh_domain_id

REPO = Path(__file__).resolve().parent.parent
pytestmark = [pytest.mark.ros, pytest.mark.slow]


def irst(*args: str, timeout: float = 300.0, domain: int | None = None
         ) -> subprocess.CompletedProcess:
    """``irst ARGS``, its ROS_DOMAIN_ID in the environment (``domain``, or a fresh one)."""
    return subprocess.run([sys.executable, '-m', 'irst_ros.cli', *args], cwd=REPO,
                          env=ros_env(fresh_domain_id() if domain is None else domain),
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def start_irst(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'irst_ros.cli', *args], cwd=REPO,
                            env=ros_env(fresh_domain_id()), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
                            start_new_session=True)


def check_recorded_run(out: Path, done: subprocess.CompletedProcess, name: str,
                       states: int) -> None:
    """What every `irst up` run must leave: a record per run with every state, in the
    bag too at its own stamps, and a report with the monitor, the loops and the LOS."""
    assert done.returncode == 0, done.stdout + done.stderr
    records = sorted(out.rglob('run.npz'))
    assert len(records) == len(Scenario.load(name).runs)
    for record in records:
        with np.load(record) as rec:
            assert rec['t'].size == states and np.all(np.diff(rec['t']) > 0)
            assert np.all(np.isfinite(rec['x']))
        assert (record.parent / 'states.png').stat().st_size > 1000
        # Every state in the bag too: the state writer keeps enough history that a
        # recorder that falls behind for a moment catches up (irst_ros.ros.qos).
        counts = {n: c for n, _, c in info(record.parent / 'bag').topics}
        assert counts['/irst/joint_states'] == states
        # Logged at simulated time, the states at their own stamps, with no /clock read.
        assert '/clock' not in counts
        recorded = read_joint_states(record.parent / 'bag')
        assert np.array_equal(recorded['log_time'] * 1e-9, recorded['t'])
    report = (out / 'report.md').read_text()
    assert 'Stability monitor' in report and f'report: {out / "report.md"}' in done.stdout
    # The loops of the plan (computed beside the run) and the pointing error.
    assert '| pitch | sampled |' in report and (out / 'loops' / 'bode.png').is_file()
    assert 'Line-of-sight error' in report


RUN_ELSEWHERE = ('fig2', 'friction', 'sensors', 'ship')
"""Scenarios whose own end-to-end tests below run them and check what they leave (fig2:
the paper reproduction's runs)."""


HEADLESS = [n for n in available() if n not in RUN_ELSEWHERE]

SIDE_BY_SIDE = 2
"""Headless runs at once: a 1 s run is mostly start-up, shut-down and its report, so two
at a time (each on its own domain, as `irst up` runs side by side never hear each other)
take about half the wall time of one after the other on two cores."""


@pytest.fixture(scope='module')
def headless_runs(tmp_path_factory) -> dict[str, tuple[Path, subprocess.CompletedProcess]]:
    """``irst up NAME --duration 1.0`` of every scenario of :data:`HEADLESS`, two at a
    time: {name: (run directory, the finished process)}."""
    from concurrent.futures import ThreadPoolExecutor
    root = tmp_path_factory.mktemp('headless')

    def up(name: str) -> tuple[Path, subprocess.CompletedProcess, int]:
        out, domain = root / name, fresh_domain_id()
        return out, irst('up', name, '--duration', '1.0', '--output', str(out),
                         domain=domain), domain
    with ThreadPoolExecutor(SIDE_BY_SIDE) as pool:
        return dict(zip(HEADLESS, pool.map(up, HEADLESS)))


@pytest.mark.parametrize('name', HEADLESS)
def test_every_scenario_runs_headless_to_completion(headless_runs, name):
    out, done, domain = headless_runs[name]
    check_recorded_run(out, done, name, 1001)
    # On the environment's ROS_DOMAIN_ID, as any ROS 2 tool would be.
    assert f'ROS_DOMAIN_ID={domain} ' in done.stdout, done.stdout


def test_every_scenario_has_an_end_to_end_test():
    assert set(RUN_ELSEWHERE) <= set(available())


def _wait_for_processes(out: Path, proc: subprocess.Popen, timeout: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        path = out / 'processes.json'
        if path.exists() and path.stat().st_size:
            try:
                return json.loads(path.read_text())
            except json.JSONDecodeError:
                pass
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    raise AssertionError('the runner never started its nodes')


def _wait_for_recorded_states(out: Path, n: int, timeout: float = 120.0) -> None:
    """Wait until the bag's metadata (rewritten at every flush) counts n states."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            counts = {name: c for name, _, c in info(out / 'bag').topics}
        except Exception:
            counts = {}
        if counts.get('/irst/joint_states', 0) >= n:
            return
        time.sleep(0.2)
    raise AssertionError(f'the bag never held {n} states')


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_a_node_that_dies_stops_the_run_and_is_named(tmp_path):
    out = tmp_path / 'killed'
    proc = start_irst('up', 'case2', '--duration', '60', '--output', str(out))
    pids = _wait_for_processes(out, proc)
    _wait_for_recorded_states(out, 500)   # well into the run
    os.kill(pids['pitch_controller'], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 3
    assert 'pitch_controller' in stderr and 'status -9' in stderr
    assert stderr.strip().count('\n') == 0   # one line, no traceback
    time.sleep(0.5)
    assert not [label for label, pid in pids.items() if _alive(pid)]


@pytest.mark.parametrize('sig, code, word', [(signal.SIGINT, 130, 'interrupted'),
                                             (signal.SIGTERM, 143, 'terminated')])
def test_ctrl_c_or_sigterm_stops_every_node_and_leaves_a_readable_record(tmp_path, sig, code,
                                                                        word):
    # SIGTERM is what timeout(1), systemd and CI runners send; by default it ended the
    # runner at once and left every node running.
    out = tmp_path / 'interrupted'
    proc = start_irst('up', 'case2', '--duration', '60', '--output', str(out))
    pids = _wait_for_processes(out, proc)
    _wait_for_recorded_states(out, 500)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code and word in stderr and 'Traceback' not in stderr, \
        (proc.returncode, stderr[-4000:])
    time.sleep(0.5)
    assert not [label for label, pid in pids.items() if _alive(pid)]
    with np.load(out / 'run.npz') as rec:
        seen = rec['t']
    # The recorder was interrupted too, so it closed its bag: readable without recover.
    # It holds what the runner saw, but for the few states still queued in DDS when the
    # interrupt reached it (the plant is stopped first, so no more are made).
    bag = read_joint_states(out / 'bag')
    assert bag['t'].size >= 500 and np.all(np.diff(bag['t']) > 0)
    assert abs(int(bag['t'].size) - int(seen.size)) <= 50   # either may hold a few more
    n = min(bag['t'].size, seen.size)
    np.testing.assert_array_equal(bag['t'][:n], seen[:n])


def test_a_realtime_plant_runs_alone(tmp_path):
    # Nothing answers it: its wait list is empty, which a parameter file cannot type.
    alone = [n for n in Scenario.load('scan').nodes if n != 'plant']
    done = irst('up', 'scan', '--mode', 'realtime', '--duration', '1.0', '--no-report',
                '--output', str(tmp_path / 'alone'),
                *[a for n in alone for a in ('--leave-out', n)])
    assert done.returncode == 0, done.stderr
    with np.load(tmp_path / 'alone' / 'run.npz') as rec:
        assert rec['t'].size > 500 and np.all(np.isfinite(rec['x']))


def test_a_realtime_run(tmp_path):
    done = irst('up', 'scan', '--mode', 'realtime', '--duration', '2.0', '--no-report',
                '--output', str(tmp_path / 'rt'))
    assert done.returncode == 0, done.stderr
    # Realtime does not wait for readers: one that joins late misses the start.
    with np.load(tmp_path / 'rt' / 'run.npz') as rec:
        # Stamps are simulated time from the wall clock's start: epoch-sized, so float
        # seconds keep ~0.1 us; the steps are 1 ms to that precision.
        steps = np.diff(rec['t']) * 1e9
        # A realtime reader may miss states on a loaded machine: steps are whole ms.
        whole = np.round(steps / 1e6)
        assert rec['t'].size > 50 and np.all(whole >= 1)
        assert np.abs(steps - whole * 1e6).max() < 1e3


@pytest.mark.parametrize('args, message', [
    (['up', 'warp'], 'unknown scenario'),
    (['up', 'case2', '--leave-out', 'tracker'], 'cannot leave out tracker'),
    (['up', 'case2', '--leave-out', 'plant'], 'plant cannot be left out'),
    (['up', 'case2', '--set', 'k2'], 'NAME=VALUE'),
    (['up', 'case2', '--set', 'gimbal.k2=[6'], 'is not a YAML value'),
    (['atlas', '--k-v', '0', '1', 'inf'], 'finite'),     # once an OverflowError traceback
    (['atlas', '--omega', '0', 'inf', '5'], 'finite'),
])
def test_user_mistakes_give_one_line_and_a_non_zero_exit(tmp_path, args, message):
    done = irst(*args, '--output', str(tmp_path / 'run'), timeout=60)
    assert done.returncode == 2 and message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / 'run').exists()   # nothing left behind


def test_launch_arguments_plan_what_irst_up_plans_and_refuse_mistakes(tmp_path):
    """The launch file's plan, without a ROS 2 command line (test_ros2_cli runs it)."""
    from irst_ros.errors import ConfigError
    from irst_ros.launch_args import defaults, stack_from_arguments
    from irst_ros.scenario import Scenario, plan
    declared = set(executables())
    args = {**defaults(), 'output': str(tmp_path / 'run'), 'duration': '1.5',
            'disturbance': 'false'}
    stack, directory = stack_from_arguments(args)
    assert directory == tmp_path / 'run' and {n.exe for n in stack.nodes} <= declared
    assert stack == plan(Scenario.load('scan'), leave_out=['disturbance'],
                         overrides={'plant': {'stop_after': 1.5}}, bag=directory / 'bag')
    viewed, _ = stack_from_arguments({**args, 'view': 'true', 'view_port': '9001',
                                      'output': str(tmp_path / 'viewed')})
    assert viewed == plan(Scenario.load('scan'), leave_out=['disturbance'],
                          overrides={'plant': {'stop_after': 1.5}},
                          bag=tmp_path / 'viewed' / 'bag', view_port=9001)
    assert [n.overrides['port'] for n in viewed.nodes if n.label == 'viewer'] == [9001]
    followers = dict(viewed.processes())['followers']
    assert 'viewer' in [n.label for n in followers]    # never in the loop's process
    for bad, message in [({'scenario': 'nosuch'}, "unknown scenario 'nosuch'"),
                         ({'view': 'yes please'}, 'must be true or false'),
                         ({'view': 'true', 'view_port': 'http'}, 'not a port number'),
                         ({'duration': 'soon'}, 'is not a number'),
                         ({'record': 'maybe'}, 'must be true or false'),
                         ({'run': '7'}, 'has runs 0 to 0'),
                         ({'namespace': 'g2'}, 'must be absolute')]:
        with pytest.raises(ConfigError, match=message):
            stack_from_arguments({**args, **bad})


def test_paper_reproduction_writes_figures_and_eigenvalue_tables(tmp_path):
    """irst paper end to end; fig 2's three runs (irst up fig2 run by run) are read
    back too: from q2(0) = 0 pitch never moves, from 10 and 30 degrees it swings, more
    from 30."""
    out = tmp_path / 'paper'
    done = irst('paper', '--duration', '1.0', '--output', str(out), timeout=600)
    assert done.returncode == 0, done.stderr
    swing = []
    for i in (1, 2, 3):
        with np.load(out / 'runs' / 'fig2' / f'run{i}' / 'run.npz') as rec:
            assert rec['t'].size == 1001 and np.all(np.diff(rec['t']) > 0)
            swing.append(float(np.ptp(rec['x'][:, 1])))
            assert rec['x'][-1, 3] > 2.5   # M_A = 10 N m spins the turret up
        counts = {n: c for n, _, c in info(out / 'runs' / 'fig2' / f'run{i}' / 'bag').topics}
        assert counts['/irst/joint_states'] == 1001
    assert swing[0] < 1e-12 < swing[1] < swing[2]
    text = (out / 'paper.md').read_text()
    for png in ('fig2_3.png', 'case1.png', 'case2.png', 'case3.png'):
        assert (out / png).stat().st_size > 1000 and f'({png})' in text
    # fig 2-3's claim is checked on the runs, and holds even in 1 s.
    assert 'This agrees with the paper.' in text
    # A 1 s run is too short for an envelope rate: the report says so, it does not pretend.
    assert text.count('too short to measure a rate') == 3
    # DESIGN §2's eigenvalues at rest, and erratum 7 at the spin.
    assert '+0.0000+2.5000j' in text and '-0.1250+2.4969j' in text and '+0.2500+4.4651j' in text
    assert 'erratum 7' in text and 'erratum 5' in text


def test_layouts_put_the_loop_and_the_followers_in_processes():
    from irst_ros.scenario import Scenario, plan
    scan = Scenario.load('scan')
    composed = plan(scan, bag='/tmp/x').processes()
    assert [(label, [n.label for n in nodes]) for label, nodes in composed] == [
        ('loop', ['plant', 'azimuth_controller', 'pitch_controller', 'roll_controller',
                  'disturbance']), ('followers', ['stability_monitor', 'recorder'])]
    assert [label for label, _ in plan(scan, layout='separate').processes()][0] == 'plant'
    assert [label for label, _ in plan(scan, layout='single').processes()] == ['stack']
    # A group of one node is that node's own process.
    alone = plan(scan, leave_out=['stability_monitor'], bag='/tmp/x').processes()
    assert [label for label, _ in alone] == ['loop', 'recorder']


def test_container_arguments_are_checked():
    from irst_ros.container import segments
    assert segments(['plant', '--ros-args', '-r', '__node:=plant', '--', 'recorder']) == [
        ('plant', ['--ros-args', '-r', '__node:=plant']), ('recorder', [])]
    for bad, message in [(['tracker'], "unknown executable 'tracker'"), ([], 'at least one')]:
        with pytest.raises(ValueError, match=message):
            segments(bad)
    done = subprocess.run([sys.executable, '-m', 'irst_ros.container', 'plant', '--',
                           'tracker'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "unknown executable 'tracker'" in done.stderr


@pytest.mark.ros
@pytest.mark.slow
def test_a_lockstep_run_is_the_same_bit_for_bit_in_every_layout_and_under_load(tmp_path):
    """The same states, torques and serialized commands, message for message, in the
    three layouts, and in the default one again beside a process that burns a core."""
    from concurrent.futures import ThreadPoolExecutor
    runs = {}
    layouts = ('separate', 'composed', 'single', 'loaded')

    def up(layout: str) -> subprocess.CompletedProcess:
        # The loaded run shares the machine with a process that burns a core (and with
        # the run beside it: two at a time, as the headless runs above).
        hog = (subprocess.Popen([sys.executable, '-c', 'while True: pass'])
               if layout == 'loaded' else None)
        try:
            return irst('up', 'scan', '--duration', '1.0', '--no-report', '--output',
                        str(tmp_path / layout),
                        '--layout', 'composed' if layout == 'loaded' else layout, timeout=300)
        finally:
            if hog is not None:
                hog.kill()
                hog.wait()
    with ThreadPoolExecutor(SIDE_BY_SIDE) as pool:
        finished = dict(zip(layouts, pool.map(up, layouts)))
    for layout, done in finished.items():
        out = tmp_path / layout
        assert done.returncode == 0, done.stderr
        assert not (out / 'report.md').exists() and 'irst analyze' in done.stdout
        bag = read_joint_states(out / 'bag')
        torques = [data for topic, _, data, _ in iter_raw(out / 'bag')
                   if topic == '/irst/roll/torque_cmd']
        with np.load(out / 'run.npz') as run:
            np.testing.assert_array_equal(run['x'], bag['x'])
            runs[layout] = (bag['t'], bag['x'], bag['effort'], torques)
        loop = json.loads((out / 'loop.json').read_text())
        assert loop['layout'] == ('composed' if layout == 'loaded' else layout)
        # CPU per process, where the run was long enough for a measuring window
        assert set(loop.get('cpu', loop['processes'])) == set(loop['processes'])
        counts = {name: n for name, _, n in info(out / 'bag').topics}
        assert counts['/irst/joint_states'] == 1001 and counts['/irst/disturbance'] == 1001
    for layout in ('composed', 'single', 'loaded'):
        for a, b in zip(runs[layout], runs['separate']):
            if isinstance(a, list):
                # The serialized bytes, message for message. Every state is guaranteed in
                # a bag; a command topic may lose its first answers if the recorder's
                # reader matches that controller late (it then gets the writer's history
                # and everything after), so compare the common tail.
                n = min(len(a), len(b))
                assert n >= 100 and a[-n:] == b[-n:], layout
            else:
                np.testing.assert_array_equal(a, b)


@pytest.mark.ros
@pytest.mark.parametrize('delay', [0.1, 0.4, 0.8])
def test_ctrl_c_while_a_container_starts_ends_it_cleanly(tmp_path, delay):
    """Signals are held until the nodes exist (irst_ros.entry): a Ctrl-C (twice, as a
    terminal and launch send it) during the imports or the node creation ends the
    process with 0, no traceback, instead of being lost or shutting rclpy down under
    the nodes."""
    from irst_ros.runner import commands
    from irst_ros.scenario import Scenario, plan
    stack = plan(Scenario.load('scan'), leave_out=['stability_monitor', 'recorder'])
    ((_, argv),) = commands(stack, tmp_path)
    log = open(tmp_path / 'loop.log', 'w')
    proc = subprocess.Popen(argv, env=ros_env(fresh_domain_id()), stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    try:
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    out = (tmp_path / 'loop.log').read_text()
    assert rc == 0 and 'Traceback' not in out, out


def test_the_measured_frequency_response_of_the_running_stack_overlays_the_prediction(
        tmp_path):
    """Issue 15: scenario frf through real processes and DDS, its bag analysed; the
    closed-loop response measured by H1 is within 1 dB and 5 deg of the linear sampled
    loop wherever coherence exceeds 0.9, over the sweep's band."""
    out = tmp_path / 'frf'
    # The run's own report is the headless run's to test (frf is one of HEADLESS).
    done = irst('up', 'frf', '--no-report', '--output', str(out), timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    done = irst('analyze', str(out / 'bag'), '--frf', timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    figures = json.loads((out / 'bag_analysis' / 'frf.json').read_text())
    assert figures['axis'] == 'pitch' and figures['saturation_share'] == 0.0
    assert figures['band_hz'][0] < 0.4 and figures['band_hz'][1] > 39.0
    assert figures['coherent_points'] > 0.8 * figures['points']
    assert figures['ps_max_error_db'] < 1.0 and figures['ps_max_error_deg'] < 5.0, figures
    assert figures['operating_point']['omega'] == pytest.approx(2 * np.pi, rel=1e-3)
    assert (out / 'bag_analysis' / 'frf.png').stat().st_size > 10_000


def test_the_sweep_moves_to_the_chosen_axis_in_both_front_ends(tmp_path):
    from irst_ros.errors import ConfigError
    from irst_ros.launch_args import defaults, stack_from_arguments
    from irst_ros.scenario import sweep_of, sweep_overrides
    frf = Scenario.load('frf')
    assert sweep_of(frf).axis == 'pitch' and sweep_of(frf).band_hz == (0.3, 40.0)
    moved = sweep_overrides(frf, 'roll')
    assert sweep_of(frf, moved).axis == 'roll'
    stack, _ = stack_from_arguments({**defaults(), 'scenario': 'frf', 'sweep_axis': 'roll',
                                     'output': str(tmp_path / 'run')})
    disturbance = next(n for n in stack.nodes if n.label == 'disturbance')
    assert disturbance.overrides['roll.log_chirp.enabled'] is True
    assert disturbance.overrides['pitch.log_chirp.enabled'] is False
    with pytest.raises(ConfigError, match='injects no sweep'):
        sweep_overrides(Scenario.load('scan'), 'roll')
    with pytest.raises(ConfigError, match='must be one of'):
        sweep_overrides(frf, 'yaw')
    done = irst('analyze', str(tmp_path / 'nosuch'), '--frf', timeout=60)
    assert done.returncode == 2 and 'not a bag' in done.stderr


def test_the_friction_scenario_sticks_and_slips_as_the_core_loop_does(tmp_path):
    """`irst up friction` across real processes: the recorded states equal the core's
    loop (ServoPlant with friction, and the laws) bit for bit, the bag's friction topic (read with
    rosbags) holds the plant's friction torque for every state, and the report gives
    the stick-slip figures."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    from irst_ros.analysis.loops import setup_from_scenario
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.control import LawState, control_step
    from irst_ros.core.friction import Friction
    from irst_ros.core.inputs import applied_torque
    from irst_ros.core.servo import ServoPlant
    out = tmp_path / 'friction'
    done = irst('up', 'friction', '--duration', '6.0', '--output', str(out))
    check_recorded_run(out, done, 'friction', 6001)
    scenario = Scenario.load('friction')
    setup = setup_from_scenario(scenario)
    plant_values = parameters_for([defaults_file(), scenario.path], '/irst/plant')
    friction = Friction.from_values(plant_values)
    limit = float(plant_values['torque_limit'])
    plant = ServoPlant(setup.gimbal, setup.model, friction=friction)
    x, laws = [0.0] * 6, [LawState() for _ in range(3)]
    xs, torques = [x], [[0.0, 0.0, 0.0]]
    for _ in range(6000):
        cmd = []
        for j in range(3):
            torque, laws[j], _ = control_step(setup.laws[j], laws[j], x[j], x[3 + j],
                                              setup.period, setup.gimbal.damping[j], limit)
            cmd.append(torque)
        x = plant.step(x, applied_torque(cmd, [0.0, 0.0, 0.0], limit)[0], setup.period,
                       int(plant_values['substeps']))
        xs.append(x)
        torques.append(plant.friction_torque)
    states = read_joint_states(out / 'bag')
    np.testing.assert_array_equal(states['x'], np.array(xs))
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(out / 'bag') as reader:
        got = [store.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages()
               if c.topic == '/irst/friction']
    assert len(got) == 6001
    got.sort(key=lambda m: (m.header.stamp.sec, m.header.stamp.nanosec))
    assert list(got[0].name) == ['azimuth', 'pitch', 'roll']
    np.testing.assert_array_equal(np.array([list(m.effort) for m in got[1:]]),
                                  np.array(torques[1:]))
    # Stuck for the first seconds while the integrator winds up, then one slip at least.
    azimuth = np.array(xs)[:, 3]
    assert azimuth[1000] == 0.0 and azimuth.max() > 0.01
    figures = json.loads((out / 'friction.json').read_text())
    assert figures['pitch']['stuck_share'] == 1.0 and figures['azimuth']['slips'] >= 1
    # Friction's share of the rate error, in one run's report: the recorded run's figure
    # (as the friction table computes it) beside the core loop's run without friction.
    shares = json.loads((out / 'friction_share.json').read_text())
    rate = shares['rate_error_rms_azimuth']
    assert rate['with_friction'] == pytest.approx(figures['azimuth']['rate_error_rms'],
                                                  rel=1e-9)
    assert rate['without'] < 0.1 * rate['with_friction'] and rate['share'] > 0.9
    assert "friction's share" in (out / 'report.md').read_text()
    assert "friction's share of the azimuth rate error" in done.stdout
    # ... and irst analyze of the bag, told the scenario, gives the same table.
    analysed = irst('analyze', str(out / 'bag'), '--scenario', 'friction', '--output',
                    str(tmp_path / 'analysis'))
    assert analysed.returncode == 0, analysed.stderr
    text = (tmp_path / 'analysis' / 'report.md').read_text()
    assert f"| azimuth rate error RMS (rad/s) | {rate['with_friction']:.5g} | " in text
    assert 0.0 < figures['azimuth']['stuck_share'] < 1.0
    assert '### Friction' in (out / 'report.md').read_text()
    assert 'friction: azimuth stuck' in done.stdout


def test_the_loops_close_on_what_the_sensors_read(tmp_path):
    """`irst up sensors` across real processes: the controllers read
    measured/joint_states, so the run equals the core loop whose laws read the sensor
    model (gyro noise, bias walk, lag, delay, encoder counts) bit for bit, and the bag
    holds both the truth and the readings; the report compares them."""
    from irst_ros.analysis.loops import setup_from_scenario
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.control import LawState, control_step
    from irst_ros.core.fast import FastPlant
    from irst_ros.core.inputs import applied_torque
    from irst_ros.core.plant_config import PlantConfig
    from irst_ros.core.sensors import SensorModel
    out = tmp_path / 'sensors'
    done = irst('up', 'sensors', '--duration', '3.0', '--output', str(out))
    check_recorded_run(out, done, 'sensors', 3001)
    scenario = Scenario.load('sensors')
    setup = setup_from_scenario(scenario)
    cfg = PlantConfig.from_values(parameters_for([defaults_file(), scenario.path],
                                                 '/irst/plant'))
    plant, sensors = FastPlant(setup.gimbal, setup.model), SensorModel(cfg.sensors, cfg.dt)
    x, laws = list(cfg.initial_state), [LawState() for _ in range(3)]
    xs, seen = [x], []
    for _ in range(3000):
        angles, rates = sensors.read(x)
        seen.append([*angles, *rates])
        cmd = []
        for j in range(3):
            torque, laws[j], _ = control_step(setup.laws[j], laws[j], angles[j], rates[j],
                                              cfg.dt, setup.gimbal.damping[j],
                                              cfg.torque_limit)
            cmd.append(torque)
        x = plant.step(x, applied_torque(cmd, [0.0, 0.0, 0.0], cfg.torque_limit)[0], cfg.dt,
                       cfg.substeps)
        xs.append(x)
    states = read_joint_states(out / 'bag')
    np.testing.assert_array_equal(states['x'], np.array(xs))
    measured = read_joint_states(out / 'bag', '/irst/measured/joint_states')
    assert measured['t'].size == 3001
    np.testing.assert_array_equal(measured['x'][:3000], np.array(seen))   # the last: after
    figures = json.loads((out / 'sensors.json').read_text())
    assert figures['pitch']['gyro_error_rms'] > 1e-3            # the noise is in the loop
    report = (out / 'report.md').read_text()
    assert '### Sensors' in report and 'The gyro noise alone, through the linear loop' in report
    assert figures['noise_jitter']['pitch_rms_rad'] > 1e-5
    # irst analyze of the bag, told the scenario, says the same.
    analysis = irst('analyze', str(out / 'bag'), '--scenario', 'sensors',
                    '--output', str(tmp_path / 'analysis'))
    assert analysis.returncode == 0, analysis.stdout + analysis.stderr
    assert 'The gyro noise alone' in (tmp_path / 'analysis' / 'report.md').read_text()


def test_the_ship_holds_its_line_of_sight_as_the_core_loop_does(tmp_path):
    """`irst up ship` across real processes: the laws read inertial/joint_states, and the
    run equals the core loop (ServoPlant on the base, laws on the line of sight in inertial
    space) bit for bit; the bag holds the base motion; the report gives the isolation."""
    from irst_ros.analysis.loops import setup_from_scenario
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.control import LawState, control_step
    from irst_ros.core.inputs import applied_torque
    from irst_ros.core.plant_config import PlantConfig
    from irst_ros.core.servo import ServoPlant
    out = tmp_path / 'ship'
    done = irst('up', 'ship', '--duration', '4.0', '--output', str(out))
    check_recorded_run(out, done, 'ship', 4001)
    scenario = Scenario.load('ship')
    setup = setup_from_scenario(scenario)
    cfg = PlantConfig.from_values(parameters_for([defaults_file(), scenario.path],
                                                 '/irst/plant'))
    plant = ServoPlant(setup.gimbal, setup.model, base=cfg.base)
    x, laws = list(cfg.initial_state), [LawState() for _ in range(3)]
    plant.reset(x, 0.0)
    xs, los = [x], [[*plant.los, *plant.los_rate]]
    for k in range(4000):
        cmd = []
        for j in range(3):
            torque, laws[j], _ = control_step(setup.laws[j], laws[j], plant.los[j],
                                              plant.los_rate[j], cfg.dt,
                                              setup.gimbal.damping[j], cfg.torque_limit)
            cmd.append(torque)
        x = plant.step(x, applied_torque(cmd, [0.0, 0.0, 0.0], cfg.torque_limit)[0], cfg.dt,
                       cfg.substeps, t0=k * cfg.dt)
        xs.append(x)
        los.append([*plant.los, *plant.los_rate])
    np.testing.assert_array_equal(read_joint_states(out / 'bag')['x'], np.array(xs))
    inertial = read_joint_states(out / 'bag', '/irst/inertial/joint_states')
    np.testing.assert_array_equal(inertial['x'], np.array(los))
    base = read_joint_states(out / 'bag', '/irst/base/motion')
    np.testing.assert_allclose(base['x'][:, :3], cfg.base.angles(base['t']), atol=1e-15)
    figures = json.loads((out / 'base.json').read_text())
    assert figures['isolation_elevation_db'] < -20 and figures['isolation_roll_db'] < -20
    assert '### Moving base' in (out / 'report.md').read_text()
