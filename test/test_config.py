"""Parameter files: rcl's precedence and wildcards, and clear errors for bad files."""

from __future__ import annotations

from pathlib import Path

import pytest

from irst_ros.config import node_pattern_matches, parameters_for, read_parameter_file
from irst_ros.core.plant_config import PlantConfig
from irst_ros.errors import ConfigError, ParameterError

from conftest import default_values


@pytest.mark.parametrize('pattern, fqn, expected', [
    ('/**', '/irst/plant', True), ('/**/plant', '/plant', True),
    ('/**/plant', '/irst/plant', True), ('/**/plant', '/irst/roll_controller', False),
    ('/irst/*', '/irst/plant', True), ('/irst/*', '/a/irst/plant', False),
    ('plant', '/plant', True), ('/irst/plant', '/irst2/plant', False),
])
def test_node_patterns(pattern, fqn, expected):
    assert node_pattern_matches(pattern, fqn) is expected


def test_specific_sections_outrank_general_ones_whatever_the_order(tmp_path):
    a = tmp_path / 'a.yaml'
    a.write_text('/**/plant:\n  ros__parameters:\n    x: 1\n'
                 '/**:\n  ros__parameters:\n    x: 2\n    y: 2\n')
    b = tmp_path / 'b.yaml'
    b.write_text('/irst/plant:\n  ros__parameters:\n    y: 3\n    g: {k: 4}\n')
    assert parameters_for([a, b], '/irst/plant') == {'x': 1, 'y': 3, 'g.k': 4}
    assert parameters_for([a, b], '/irst/other') == {'x': 2, 'y': 2}


@pytest.mark.parametrize('text, match', [
    ('[1, 2', 'not valid YAML'), ('- 1\n', 'not a ROS 2 parameter file'),
    ('/**:\n  params: {}\n', 'has no ros__parameters'),
    ('/**:\n  ros__parameters:\n    g: {k: 1}\n    x: 1\n    g: {k: 2}\n', "'g' appears twice"),
    ('/**:\n  ros__parameters:\n    g: {k: 1, k: 2}\n', "'k' appears twice"),
])
def test_bad_files_are_named(tmp_path, text, match):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        read_parameter_file(path)
    with pytest.raises(ConfigError, match='cannot read'):
        read_parameter_file(tmp_path / 'missing.yaml')


def test_the_fast_yaml_reads_every_config_file_as_pyyamls_own_parser_does():
    """The project parses YAML with libyaml (irst_ros.yaml_io); PyYAML's pure-Python
    parser, an independent implementation, must read every shipped file the same, and
    the emitter must write what PyYAML's writes."""
    import yaml

    from irst_ros import yaml_io
    from irst_ros.config import config_dir
    assert yaml_io.SafeLoader is getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    files = sorted(config_dir().rglob('*.yaml'))
    assert len(files) > 10
    for path in files:
        text = path.read_text()
        assert yaml_io.load(text, unique_keys=True) == yaml.load(text, Loader=yaml.SafeLoader)
        doc = yaml.safe_load(text)
        assert yaml_io.dump(doc, sort_keys=False) == yaml.safe_dump(doc, sort_keys=False)


def test_default_plant_config_is_valid():
    cfg = PlantConfig.from_values(default_values())
    assert cfg.period_ns == 1_000_000 and cfg.dt == 1e-3
    assert cfg.wait_for == ('azimuth/torque_cmd', 'pitch/torque_cmd', 'roll/torque_cmd',
                            'disturbance')


@pytest.mark.parametrize('key, value, match', [
    ('substeps', 0, 'substeps'), ('torque_limit', -1.0, 'torque_limit'),
    ('mode', 'fast', 'mode must be one of'), ('model', 'lumped', 'model must be one of'),
    ('initial_position', [0.0, 1.0], 'three finite numbers'),
    ('initial_velocity', [0.0, float('nan'), 0.0], 'three finite numbers'),
    ('lockstep.wait_for', ['yaw/torque_cmd'], 'unknown input'),
    ('lockstep.wait_for', [''], 'would never step'),
    ('max_input_magnitude', 1.0, 'at least torque_limit'),
    ('gimbal.I3B', 5.0, 'gimbal.I3B'),
])
def test_bad_plant_values_are_named(key, value, match):
    values = default_values()
    values[key] = value
    with pytest.raises(ParameterError, match=match):
        PlantConfig.from_values(values)


def test_a_realtime_plant_alone_is_planned_with_an_empty_wait_list():
    from irst_ros.scenario import Scenario, plan
    scenario = Scenario.load('scan')
    alone = [n for n in scenario.nodes if n != 'plant']
    (launch,) = plan(scenario, mode='realtime', leave_out=alone).nodes
    wait_for = launch.overrides['lockstep.wait_for']
    assert wait_for == ['']   # what a parameter file can type; an empty list it cannot
    cfg = PlantConfig.from_values({**default_values(), 'mode': 'realtime',
                                   'lockstep.wait_for': wait_for})
    assert cfg.wait_for == ()
    with pytest.raises(ConfigError, match='answer the plant'):
        plan(scenario, mode='lockstep', leave_out=alone)


def test_set_takes_a_whole_number_for_a_double_parameter():
    from irst_ros.cli import _parse_set, _split_overrides
    got = _split_overrides(_parse_set(['rate_hz=250', 'plant.substeps=2',
                                       'plant.initial_position=[0, 1, 0]',
                                       'pitch_controller.k_v=1',
                                       'disturbance.pitch.noise.seed=3']))
    assert got['*'] == {'rate_hz': 250.0} and isinstance(got['*']['rate_hz'], float)
    assert got['plant'] == {'substeps': 2, 'initial_position': [0.0, 1.0, 0.0]}
    assert isinstance(got['plant']['substeps'], int)
    assert isinstance(got['pitch_controller']['k_v'], float)
    assert isinstance(got['disturbance']['pitch.noise.seed'], int)
    # YAML 1.1 reads 1e-5 as a string; a double parameter takes it as the number it is.
    got = _split_overrides(_parse_set(['plant.sensors.noise_density=[1e-5, 2e-5, 0]',
                                       'pitch_controller.kp=1e3', 'plant.mode=lockstep']))
    assert got['plant'] == {'sensors.noise_density': [1e-5, 2e-5, 0.0], 'mode': 'lockstep'}
    assert got['pitch_controller']['kp'] == 1000.0


def test_a_raising_law_is_skipped_in_realtime_and_stops_a_lockstep_run():
    """``on_law_error``: the plan's choice per mode, and a bad value named with the
    choices."""
    from irst_ros.core.control import ControllerConfig
    from irst_ros.scenario import Scenario, plan
    for mode, action in (('realtime', 'skip'), ('lockstep', 'stop')):
        stack = plan(Scenario.load('case2'), mode=mode)
        actions = {n.label: n.overrides.get('on_law_error') for n in stack.nodes}
        assert {actions[f'{a}_controller'] for a in ('azimuth', 'pitch', 'roll')} == {action}
        assert actions['plant'] is None
    values = {**default_values('/irst/pitch_controller'), 'axis': 'pitch'}
    assert ControllerConfig.from_values(values).on_law_error == 'stop'   # the default
    with pytest.raises(ParameterError, match='on_law_error must be one of stop, skip'):
        ControllerConfig.from_values({**values, 'on_law_error': 'ignore'})


def test_the_plan_counts_the_readers_each_answer_and_stream_must_have_before_it_leaves():
    """Volatile answers: each answering node holds its answers until the plant and, in a
    recorded run, the recorder have matched its writer; the plant holds state 0 until
    its other streams (friction here) have the recorder too, which expects them."""
    from irst_ros.scenario import Scenario, plan
    for bag, readers in ((None, 1), (Path('unused'), 2)):
        stack = plan(Scenario.load('friction'), bag=bag)
        got = {n.label: n.overrides for n in stack.nodes}
        answering = [label for label in got if label.endswith('_controller')
                     or label == 'disturbance']
        assert answering and {got[label]['answer_readers'] for label in answering} == {readers}
        assert got['plant']['lockstep.min_output_subscribers'] == readers - 1
        assert all('answer_readers' not in got[label] for label in got
                   if label not in answering)
    assert 'friction=sensor_msgs/msg/JointState' in got['recorder']['expected_topics']


def test_every_process_of_a_stack_gets_the_stacks_dds_profiles_unless_it_has_its_own():
    """The nodes, the irst command (its runner reads joint_states) and the tests' process
    load config/fastdds.xml; a user's own profiles file wins. The file parses and says
    what it promises: writers' heartbeat 100 ms, participants announce every 0.25 s."""
    import os
    import xml.etree.ElementTree as ET

    from irst_ros.config import DDS_PROFILES_VARIABLE, config_dir, use_dds_defaults
    env: dict[str, str] = {}
    use_dds_defaults(env)
    assert env == {DDS_PROFILES_VARIABLE: str(config_dir() / 'fastdds.xml')}
    mine = {DDS_PROFILES_VARIABLE: '/home/me/profiles.xml'}
    use_dds_defaults(mine)
    assert mine == {DDS_PROFILES_VARIABLE: '/home/me/profiles.xml'}
    assert os.environ[DDS_PROFILES_VARIABLE]   # conftest gave this process the defaults
    ns = {'d': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    root = ET.parse(config_dir() / 'fastdds.xml').getroot()

    def seconds(path: str) -> float:
        node = root.find(path, ns)
        assert node is not None, path
        return int(node.find('d:sec', ns).text) + 1e-9 * int(node.find('d:nanosec', ns).text)
    assert seconds('.//d:data_writer/d:times/d:heartbeatPeriod') == 0.1
    assert seconds('.//d:participant//d:discovery_config/d:leaseAnnouncement') == 0.25


def test_the_irst_command_takes_the_stacks_dds_profiles_before_it_does_anything(monkeypatch):
    import argparse
    import os

    from irst_ros import cli
    from irst_ros.config import DDS_PROFILES_VARIABLE
    monkeypatch.delenv(DDS_PROFILES_VARIABLE, raising=False)
    seen = []

    class Parser:
        def parse_args(self, argv):
            return argparse.Namespace(func=lambda args: seen.append(
                os.environ.get(DDS_PROFILES_VARIABLE)) or 0)
    monkeypatch.setattr(cli, 'build_parser', Parser)
    monkeypatch.setattr('signal.signal', lambda *args: None)   # keep pytest's handlers
    with pytest.raises(SystemExit) as done:
        cli.main([])
    assert done.value.code == 0 and seen and seen[0].endswith('fastdds.xml')
