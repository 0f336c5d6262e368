"""The package as a ROS user meets it: the real ROS 2 Jazzy command line over the
colcon-built package (``ros2 pkg/run/topic/param/service/launch``).

The CLI is the kit in ``../shared/ros2-jazzy-cli`` (ros2cli, launch, launch_ros built
unmodified from their jazzy branches), installed once into this venv. Where the kit is
missing, these tests skip, saying how to get a ROS 2 command line.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from irst_ros.config import parameters_for
from irst_ros.runner import commands
from irst_ros.scenario import Scenario, available, plan

from rosbag2_rules import check_mcap, check_metadata_yaml
from rosutil import executables, fresh_domain_id

REPO = Path(__file__).resolve().parent.parent
KIT = REPO.parent / 'shared' / 'ros2-jazzy-cli'
VENV = Path(sys.prefix)

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.skipif(
    not (KIT / 'install.sh').is_file(),
    reason=f'no ROS 2 command line kit at {KIT}: on a ROS 2 Jazzy install, source '
           f'/opt/ros/jazzy/setup.bash and run these tests there')]


class Ros2:
    """Runs shell commands with the kit's environment and the built workspace sourced."""

    def __init__(self, install: Path, home: Path) -> None:
        self.install = install
        self.env = {k: v for k, v in os.environ.items()
                    if not k.startswith(('ROS_', 'AMENT_', 'COLCON_'))}
        self.env.update({'ROS_HOME': str(home), 'ROS_DOMAIN_ID': str(fresh_domain_id()),
                         'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                         'PYTHONUNBUFFERED': '1'})
        self.prefix = f'. {VENV}/ros2-env.sh && . {install}/setup.bash && '

    def argv(self, command: str) -> list[str]:
        return ['bash', '-c', self.prefix + command]

    def run(self, command: str, timeout: float = 60, **kwargs) -> subprocess.CompletedProcess:
        return subprocess.run(self.argv(command), env=self.env, capture_output=True,
                              text=True, timeout=timeout, stdin=subprocess.DEVNULL, **kwargs)

    def start(self, command: str, log: Path) -> subprocess.Popen:
        out = open(log, 'w')
        return subprocess.Popen(self.argv(command), env=self.env, stdout=out,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)

    def run_together(self, commands: list[str], timeout: float = 90
                     ) -> list[subprocess.CompletedProcess]:
        """Run ``commands`` at the same time (each CLI start-up is a second or two of
        Python imports); return each one's result, in order."""
        procs = [subprocess.Popen(self.argv(c), env=self.env, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
                 for c in commands]
        out = []
        for command, proc in zip(commands, procs):
            try:
                stdout, stderr = proc.communicate(timeout=timeout)
            except subprocess.TimeoutExpired:
                for p in procs:
                    p.kill()
                raise
            out.append(subprocess.CompletedProcess(command, proc.returncode, stdout, stderr))
        return out

    def until(self, command: str, ok, timeout: float = 30.0) -> subprocess.CompletedProcess:
        """Run ``command`` until ``ok(result)``: discovery takes its own time."""
        deadline = time.monotonic() + timeout
        while True:
            done = self.run(command, timeout=timeout)
            if ok(done) or time.monotonic() > deadline:
                return done
            time.sleep(0.5)


def interrupt(proc: subprocess.Popen, group: bool = True, timeout: float = 30) -> int:
    """Ctrl-C as a terminal sends it: SIGINT to the whole process group."""
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise


@pytest.fixture(scope='module')
def ros2(tmp_path_factory):
    done = subprocess.run(['bash', str(KIT / 'install.sh'), str(VENV)], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    ws = tmp_path_factory.mktemp('ros2_ws')
    pkg = ws / 'src' / 'irst_ros'
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=REPO,
                           capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        if (REPO / rel).is_file():
            (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
            (pkg / rel).write_bytes((REPO / rel).read_bytes())
    r = Ros2(ws / 'install', tmp_path_factory.mktemp('ros_home'))
    # colcon from this venv, as a user's workspace build.
    built = subprocess.run(['bash', '-c', f'. {VENV}/ros2-env.sh && colcon build'], cwd=ws,
                           env=r.env, capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stdout + built.stderr
    yield r
    r.run('ros2 daemon stop', timeout=30)


def no_traceback(text: str) -> None:
    assert 'Traceback' not in text and 'KeyboardInterrupt' not in text, text[-4000:]


def tune_by_topic(ros2: Ros2, axis: str, k_v: float) -> None:
    """Publish a gain on the tuning topic at default QoS; the parameter follows."""
    pub = ros2.run(f'ros2 topic pub --once -w 1 /irst/{axis}/tune/k_v std_msgs/msg/Float64 '
                   f'"{{data: {k_v}}}"', timeout=30)
    assert pub.returncode == 0, pub.stderr
    done = ros2.until(f'ros2 param get /irst/{axis}_controller k_v',
                      lambda d: str(k_v) in d.stdout)
    assert f'Double value is: {k_v}' in done.stdout, done.stdout


def test_pkg_executables_lists_every_executable(ros2):
    done = ros2.run('ros2 pkg executables irst_ros')
    assert done.returncode == 0, done.stderr
    assert sorted(line.split()[1] for line in done.stdout.splitlines()) == executables()


@pytest.mark.parametrize('exe', [e for e in executables() if e != 'irst'])
def test_help_prints_the_parameters_and_exits_0(ros2, exe):
    done = ros2.run(f'ros2 run irst_ros {exe} --help')
    assert done.returncode == 0, done.stdout + done.stderr
    if exe == 'container':
        assert done.stdout.startswith('usage: ros2 run irst_ros container')
    else:
        assert 'parameters:' in done.stdout and 'default' in done.stdout
    no_traceback(done.stdout + done.stderr)


TOOLS_RATE_HZ = 250
"""The realtime plant's rate for the default-QoS tools: what is tested is that their QoS
fits the stack's (nothing lost), not how fast a Python echo is. The suite's other worker
loads both cores meanwhile; at 1 kHz a Python `ros2 topic hz` then measured 844 Hz."""


def test_topic_tools_and_services_at_default_qos(ros2, tmp_path):
    plant = ros2.start(f"ros2 run irst_ros plant --ros-args -p mode:=realtime "
                       f"-p rate_hz:={TOOLS_RATE_HZ:.1f} -p \"lockstep.wait_for:=['']\" "
                       f"-p initial_velocity:=[0.5,0.0,0.0]", tmp_path / 'plant.log')
    try:
        hz = ros2.run('timeout -s INT 6 ros2 topic hz /irst/joint_states', timeout=30)
        rates = [float(line.split()[-1]) for line in hz.stdout.splitlines()
                 if line.startswith('average rate')]
        assert rates and 0.8 * TOOLS_RATE_HZ < rates[-1] < 1.1 * TOOLS_RATE_HZ, \
            hz.stdout + hz.stderr
        # Default-QoS echo follows the stream live, losing nothing.
        echo = ros2.run('ros2 topic echo --once /irst/joint_states '
                        'sensor_msgs/msg/JointState', timeout=30)
        assert echo.returncode == 0 and 'velocity:' in echo.stdout, echo.stdout + echo.stderr
        assert 'lost' not in echo.stdout + echo.stderr, echo.stdout
        echo = ros2.run('timeout -s INT 4 ros2 topic echo /irst/joint_states '
                        'sensor_msgs/msg/JointState --field header.stamp.nanosec', timeout=30)
        assert echo.stdout.count('---') > 100, echo.stdout[-2000:] + echo.stderr
        assert 'lost' not in echo.stdout + echo.stderr
        diag = ros2.run('ros2 topic echo --once /diagnostics '
                        'diagnostic_msgs/msg/DiagnosticArray', timeout=30)
        assert '/irst/plant' in diag.stdout, diag.stdout + diag.stderr
        # Default-QoS pub (volatile): the plant's volatile reader takes it and applies it
        # (the effort of each state is the torque applied over the step before it).
        pub = ros2.start('ros2 topic pub -r 20 /irst/roll/torque_cmd '
                         'std_msgs/msg/Float64 "{data: 5.0}"', tmp_path / 'pub.log')
        try:
            effort = ros2.until('ros2 topic echo --once /irst/joint_states '
                                'sensor_msgs/msg/JointState --field effort',
                                lambda d: _floats(d.stdout)[-1:] == [5.0])
            assert _floats(effort.stdout)[-1:] == [5.0], effort.stdout + effort.stderr
        finally:
            interrupt(pub)   # the tool's own exit status on Ctrl-C is not ours to check
        log = (tmp_path / 'plant.log').read_text()
        assert 'incompatible' not in log.lower(), log
        for srv, typ, req, want in [
                ('set_paused', 'std_srvs/srv/SetBool', '{data: true}', 'paused at'),
                ('step', 'std_srvs/srv/Trigger', '{}', 'advancing 1 period'),
                ('set_paused', 'std_srvs/srv/SetBool', '{data: false}', 'running from'),
                ('reset', 'std_srvs/srv/Trigger', '{}', 'state returns')]:
            done = ros2.until(f'ros2 service call /irst/plant/{srv} {typ} "{req}"',
                              lambda d: 'success=True' in d.stdout)
            assert 'success=True' in done.stdout and want in done.stdout, done.stdout
    finally:
        rc = interrupt(plant)
    assert rc == 0, (tmp_path / 'plant.log').read_text()
    no_traceback((tmp_path / 'plant.log').read_text())


def _floats(text: str) -> list[float]:
    """The numbers ``ros2 topic echo --field`` printed, in order."""
    import re
    return [float(x) for x in re.findall(r'-?\d+\.\d+(?:e[-+]?\d+)?', text)]


def test_controller_named_by_its_axis_and_param_tools(ros2, tmp_path):
    ctl = ros2.start('ros2 run irst_ros controller --ros-args -p axis:=pitch',
                     tmp_path / 'controller.log')
    try:
        listed = ros2.until('ros2 node list', lambda d: '/irst/pitch_controller' in d.stdout)
        assert '/irst/pitch_controller' in listed.stdout.split(), listed.stdout
        assert '/irst/controller' not in listed.stdout.split()
        got = ros2.run('ros2 param get /irst/pitch_controller k_v')
        assert got.returncode == 0 and 'Double value is' in got.stdout, got.stdout + got.stderr
        described = ros2.run('ros2 param describe /irst/pitch_controller k_v')
        assert 'velocity feedback gain' in described.stdout and 'Min value' in described.stdout
        # Unstable (k_v > c2 = 0.5 N*m*s/rad): refused, with the predicted eigenvalue.
        refused = ros2.run('ros2 param set /irst/pitch_controller k_v 0.9')
        said = refused.stdout + refused.stderr
        assert 'Setting parameter failed' in said and 'eigenvalue' in said, said
        ok = ros2.run('ros2 param set /irst/pitch_controller k_v 0.3')
        assert 'Set parameter successful' in ok.stdout, ok.stdout + ok.stderr
        tune_by_topic(ros2, 'pitch', 0.2)
    finally:
        rc = interrupt(ctl)
    assert rc == 0
    no_traceback((tmp_path / 'controller.log').read_text())


def test_irst_up_goes_on_the_shells_domain_where_the_ros2_tools_see_it(ros2, tmp_path):
    """A user who exported ROS_DOMAIN_ID runs ``irst up`` and looks at it with ros2: the
    stack is on that domain, and a realtime run's controllers skip a raising law (the
    plan's on_law_error), as ``ros2 param get`` shows."""
    out = tmp_path / 'run'
    proc = ros2.start(f'ros2 run irst_ros irst up scan --mode realtime --duration 600 '
                      f'--no-report --output {out}', tmp_path / 'up.log')
    try:
        listed = ros2.until('ros2 node list', lambda d: '/irst/pitch_controller' in d.stdout,
                            timeout=60)
        assert {'/irst/plant', '/irst/pitch_controller'} <= set(listed.stdout.split()), \
            listed.stdout + listed.stderr
        got = ros2.run('ros2 param get /irst/pitch_controller on_law_error')
        assert 'String value is: skip' in got.stdout, got.stdout + got.stderr
    finally:
        rc = interrupt(proc)
    log = (tmp_path / 'up.log').read_text()
    assert f'ROS_DOMAIN_ID={ros2.env["ROS_DOMAIN_ID"]} ' in log, log[-4000:]
    assert rc == 130, log[-4000:]
    no_traceback(log)


def _launched(launch_pid: int) -> dict[str, tuple[str, dict]]:
    """The node processes under ``ros2 launch``: {fqn: (executable, parameters)}."""
    import psutil
    out = {}
    for child in psutil.Process(launch_pid).children(recursive=True):
        try:
            argv = child.cmdline()
        except psutil.Error:
            continue
        if '--ros-args' not in argv or not any('lib/irst_ros/' in a for a in argv[:2]):
            continue
        at = next(i for i, a in enumerate(argv[:2]) if 'lib/irst_ros/' in a)
        exe, rest = Path(argv[at]).name, argv[at + 1:]
        if exe == 'container':  # EXE ARGS -- EXE ARGS ...
            from irst_ros.container import segments
            parts = segments(rest)
        else:
            parts = [(exe, rest)]
        for node_exe, args in parts:
            rules = dict(args[i + 1].split(':=', 1) for i, a in enumerate(args)
                         if a == '-r' and args[i + 1].startswith('__'))
            files = [args[i + 1] for i, a in enumerate(args) if a == '--params-file']
            fqn = f'{rules["__ns"].rstrip("/")}/{rules["__node"]}'
            out[fqn] = (node_exe, parameters_for(files, fqn))
    return out


def _planned(name: str, work: Path, bag: Path, **kwargs) -> dict[str, tuple[str, dict]]:
    """What ``irst up`` starts for the same scenario: {fqn: (executable, parameters)}."""
    stack = plan(Scenario.load(name), bag=bag, observers=1, **kwargs)
    commands(stack, work)  # writes the overrides files, as irst up does
    return {f'{stack.namespace}/{n.label}': (n.exe, parameters_for(
        stack.parameter_files(n, work), f'{stack.namespace}/{n.label}')) for n in stack.nodes}


def launch_to_the_end(ros2: Ros2, tmp_path: Path, arguments: str, ready) -> dict:
    """``ros2 launch irst_ros irst.launch.py ARGUMENTS`` until it ends by itself (exit 0,
    no traceback); return the node processes it started, read once ``ready(launched)``
    holds of them (or after 30 s): {fqn: (executable, parameters)}."""
    proc = ros2.start(f'ros2 launch irst_ros irst.launch.py {arguments}',
                      tmp_path / 'launch.log')
    try:
        deadline = time.monotonic() + 30
        launched: dict = {}
        while not ready(launched) and time.monotonic() < deadline and proc.poll() is None:
            launched = _launched(proc.pid)
            time.sleep(0.2)
        rc = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            interrupt(proc)
    log = (tmp_path / 'launch.log').read_text()
    assert rc == 0, log[-4000:]
    no_traceback(log)
    return launched


@pytest.mark.parametrize('scenario', available())
def test_launch_of_every_scenario_equals_irst_up_and_ends_by_itself(ros2, tmp_path, scenario):
    out = tmp_path / 'run'
    want = len(plan(Scenario.load(scenario), bag=out / 'bag').nodes)
    launched = launch_to_the_end(ros2, tmp_path, f'scenario:={scenario} duration:=0.3 '
                                 f'output:={out}', lambda got: len(got) >= want)
    planned = _planned(scenario, tmp_path, out / 'bag', overrides={'plant': {'stop_after': 0.3}})
    assert sorted(launched) == sorted(planned)
    for fqn, (exe, values) in planned.items():
        got_exe, got = launched[fqn]
        assert got_exe == exe
        if fqn.endswith('/plant'):  # irst up's runner reads the states too
            values = {**values, 'lockstep.min_subscribers':
                      values['lockstep.min_subscribers'] - 1}
        assert got == values, fqn
    check_metadata_yaml((out / 'bag' / 'metadata.yaml').read_text())
    for mcap in (out / 'bag').glob('*.mcap'):
        check_mcap(str(mcap))
    from irst_ros.bag.reader import read_joint_states
    assert len(read_joint_states(out / 'bag')['t']) == 301


def test_launch_moves_the_sweep_to_the_axis_it_is_told(ros2, tmp_path):
    """sweep_axis:=roll through the real ros2 launch: the disturbance node gets the chirp
    on roll (and none on pitch), as irst up --sweep-axis roll plans it, and the bag's
    disturbance holds the chirp (from 3 s) on roll alone."""
    import numpy as np
    from irst_ros.bag.reader import read_joint_states
    from irst_ros.scenario import sweep_overrides
    out = tmp_path / 'run'
    launched = launch_to_the_end(ros2, tmp_path, f'scenario:=frf sweep_axis:=roll '
                                 f'duration:=3.5 output:={out}',
                                 lambda got: '/irst/disturbance' in got)
    moved = sweep_overrides(Scenario.load('frf'), 'roll')
    planned = _planned('frf', tmp_path, out / 'bag',
                       overrides={'plant': {'stop_after': 3.5}, **moved})
    got = launched['/irst/disturbance'][1]
    assert got == planned['/irst/disturbance'][1]
    assert got['roll.log_chirp.enabled'] is True and got['pitch.log_chirp.enabled'] is False
    effort = read_joint_states(out / 'bag', '/irst/disturbance')['effort']
    assert np.abs(effort[:, 2]).max() > 0 and np.abs(effort[:, 1]).max() == 0


def test_launch_with_view_serves_the_stack_to_foxglove(ros2, tmp_path):
    """view:=true adds the viewer the plan adds for irst up --view, among the followers,
    and a Foxglove client sees the launched stack's states and the monitor's latched laws;
    ``ros2 topic info -v`` shows the viewer reading the laws transient-local, as their
    writer offers them."""
    import socket
    from foxglove_client import FoxgloveClient
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    out = tmp_path / 'run'
    proc = ros2.start(f'ros2 launch irst_ros irst.launch.py scenario:=scan duration:=8 '
                      f'mode:=realtime view:=true view_port:={port} output:={out}',
                      tmp_path / 'launch.log')
    laws = '/irst/stability/laws'
    try:
        client = FoxgloveClient(f'ws://127.0.0.1:{port}', timeout=60)
        launched = _launched(proc.pid)
        client.until(lambda r: {'/irst/joint_states', laws} <= {
            c['topic'] for c in r.channels.values()}, 30, 'the states and laws advertised')
        client.subscribe('/irst/joint_states')
        client.until(lambda r: len(client.messages('/irst/joint_states')) > 100, 30,
                     'states through Foxglove')
        client.subscribe(laws)      # sent once, at the monitor's start: long before
        client.until(lambda r: client.messages(laws), 15, 'the latched laws')
        info = ros2.run(f'ros2 topic info -v {laws}', timeout=60).stdout
        viewer = info.split('Node name: viewer')[1].split('Node name:')[0]
        assert 'Endpoint type: SUBSCRIPTION' in viewer and 'TRANSIENT_LOCAL' in viewer, info
        rc = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            interrupt(proc)
    log = (tmp_path / 'launch.log').read_text()
    assert rc == 0, log[-4000:]
    no_traceback(log)
    planned = _planned('scan', tmp_path, out / 'bag', overrides={'plant': {'stop_after': 8.0}},
                       mode='realtime', view_port=port)
    assert sorted(launched) == sorted(planned) and '/irst/viewer' in launched
    assert launched['/irst/viewer'][1]['port'] == port


def test_launch_refuses_an_unknown_scenario_with_the_list(ros2, tmp_path):
    done = ros2.run('ros2 launch irst_ros irst.launch.py scenario:=nosuch', timeout=60)
    assert done.returncode != 0
    assert "unknown scenario 'nosuch'" in done.stdout + done.stderr
    assert 'scan' in done.stdout + done.stderr


CTRL_C_TRIES = int(os.environ.get('IRST_CTRL_C_TRIES', '2'))


@pytest.mark.parametrize('attempt', range(CTRL_C_TRIES))
def test_ctrl_c_to_a_launchs_process_group_stops_every_node_cleanly(ros2, tmp_path, attempt):
    out = tmp_path / 'run'
    proc = ros2.start(f'ros2 launch irst_ros irst.launch.py scenario:=scan output:={out}',
                      tmp_path / 'launch.log')
    # Mid-run: the recorder has written states (its metadata is flushed every second).
    deadline = time.monotonic() + 60
    from irst_ros.bag.errors import BagError
    from irst_ros.bag.reader import info
    while time.monotonic() < deadline:
        try:
            if dict((n, c) for n, _, c in info(out / 'bag').topics).get(
                    '/irst/joint_states', 0) > 200 + 300 * attempt:
                break
        except BagError:
            pass
        time.sleep(0.1)
    rc = interrupt(proc)
    log = (tmp_path / 'launch.log').read_text()
    no_traceback(log)
    assert rc == 0, log[-4000:]
    processes = len(plan(Scenario.load('scan'), bag=out / 'bag').processes())
    assert log.count('process has finished cleanly') == processes, log[-4000:]
    check_metadata_yaml((out / 'bag' / 'metadata.yaml').read_text())


def test_a_default_echo_of_every_stream_of_a_realtime_stack_loses_nothing(ros2, tmp_path):
    """The streams at the loop's rate (the states and every answer) are volatile, so a
    default ``ros2 topic echo`` joins them live. (When the answers were transient-local,
    Fast DDS reported 3 to 9 lost samples to each such echo of a 1 kHz realtime stack.)"""
    out = tmp_path / 'run'
    proc = ros2.start(f'ros2 launch irst_ros irst.launch.py scenario:=scan mode:=realtime '
                      f'duration:=600 record:=false output:={out}', tmp_path / 'launch.log')
    try:
        streams = {'/irst/joint_states': 'sensor_msgs/msg/JointState',
                   '/irst/disturbance': 'sensor_msgs/msg/JointState',
                   **{f'/irst/{a}/torque_cmd': 'std_msgs/msg/Float64'
                      for a in ('azimuth', 'pitch', 'roll')}}
        ros2.until('ros2 topic list', lambda d: all(t in d.stdout for t in streams),
                   timeout=60)
        for topic, msgtype in streams.items():
            echo = ros2.run(f'ros2 topic echo --once {topic} {msgtype}', timeout=60)
            assert echo.returncode == 0 and echo.stdout.strip(), (topic, echo.stderr)
            assert 'lost' not in echo.stdout + echo.stderr, (topic, echo.stdout)
    finally:
        rc = interrupt(proc)
    log = (tmp_path / 'launch.log').read_text()
    assert rc == 0, log[-3000:]
    no_traceback(log)


def test_every_topic_of_a_running_stack_with_default_qos_tools(ros2, tmp_path):
    """ros2 topic echo/hz at their defaults on every topic of a launched scan, and pub of
    a disturbance and a tuning value, as a user would poke at a running stack."""
    out = tmp_path / 'run'
    proc = ros2.start(f'ros2 launch irst_ros irst.launch.py scenario:=scan duration:=600 '
                      f'record:=false output:={out}', tmp_path / 'launch.log')
    try:
        ros2.until('ros2 topic list', lambda d: '/irst/stability/eigenvalues' in d.stdout,
                   timeout=60)
        topics = {
            '/irst/joint_states': 'sensor_msgs/msg/JointState',
            '/irst/azimuth/torque_cmd': 'std_msgs/msg/Float64',
            '/irst/pitch/torque_cmd': 'std_msgs/msg/Float64',
            '/irst/roll/torque_cmd': 'std_msgs/msg/Float64',
            '/irst/disturbance': 'sensor_msgs/msg/JointState',
            '/irst/stability/max_real': 'std_msgs/msg/Float64',
            '/irst/stability/eigenvalues': 'std_msgs/msg/Float64MultiArray',
            '/irst/stability/margins': 'std_msgs/msg/Float64MultiArray',
            '/irst/stability/status': 'std_msgs/msg/Float64MultiArray',
            '/irst/plant/status': 'std_msgs/msg/Float64MultiArray',
            '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
            '/clock': 'rosgraph_msgs/msg/Clock',
            '/irst/robot_description': 'std_msgs/msg/String',   # transient-local, said once
        }
        # The echoes all at once, as several terminals would. No loss is asserted here:
        # this lockstep loop runs at 1–1.5 kHz on both cores, and an echo starting up
        # beside it can fall more than the writers' 2000 samples behind (see the README).
        # The realtime tests above assert none lost, beside a loaded machine.
        echoes = ros2.run_together(
            [f'ros2 topic echo --once {topic} {msgtype}' for topic, msgtype in topics.items()])
        for topic, echo in zip(topics, echoes):
            assert echo.returncode == 0 and echo.stdout.strip(), (topic, echo.stderr)
        # a default echo adapts to the latched description's durability: it gets the URDF
        assert 'irst_gimbal' in echoes[list(topics).index('/irst/robot_description')].stdout
        # the plant's typed status names its own numbers in the layout
        assert 'figure(step,stamp_ns,' in echoes[list(topics).index('/irst/plant/status')].stdout
        # hz alone: beside ten starting echoes it printed nothing in 8 s once
        hz = ros2.run('timeout -s INT 6 ros2 topic hz /irst/pitch/torque_cmd', timeout=30)
        assert 'average rate' in hz.stdout, hz.stdout + hz.stderr
        tune_by_topic(ros2, 'roll', 0.04)
    finally:
        rc = interrupt(proc)
    log = (tmp_path / 'launch.log').read_text()
    assert rc == 0, log[-3000:]
    no_traceback(log)
