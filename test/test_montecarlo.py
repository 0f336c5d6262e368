"""Monte Carlo campaigns: the spreads, the per-sample seeding, the batch closed loop
against the scalar core loop, the metrics, scheduled faults, Dask, resume, and a sample
re-run in the ROS stack."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from irst_ros.analysis.campaign import (
    CampaignSpec, base_of, chunk_path, load_sample, run_campaign, run_chunk)
from irst_ros.core.batch import LawBatch, batch_from, closed_loop_run
from irst_ros.core.campaign import LoopMetrics, Spread, draw, sample_values, wilson_interval
from irst_ros.core.control import Gains, LawState, control_step
from irst_ros.core.fast import FastPlant
from irst_ros.core.faults import Fault, FaultSchedule, faults_as_values, faults_from_values
from irst_ros.core.inputs import applied_torque
from irst_ros.errors import ParameterError

REPO = Path(__file__).resolve().parent.parent


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'campaign.yaml'
    path.write_text(text)
    return path


# --- spreads and draws ---------------------------------------------------------------------

@pytest.mark.parametrize('entry, reference', [
    ({'distribution': 'normal', 'mean': 2.0, 'std': 0.5, 'bounds': [1.5, 3.5]},
     stats.truncnorm((1.5 - 2.0) / 0.5, (3.5 - 2.0) / 0.5, loc=2.0, scale=0.5)),
    ({'distribution': 'uniform', 'low': -1.0, 'high': 4.0}, stats.uniform(-1.0, 5.0)),
    ({'distribution': 'loguniform', 'low': 0.1, 'high': 100.0}, stats.loguniform(0.1, 100.0)),
    ({'distribution': 'loguniform', 'low': 0.1, 'high': 100.0, 'bounds': [1.0, 1e6]},
     stats.loguniform(1.0, 100.0)),
])
def test_each_spread_draws_its_distribution(entry, reference):
    """Kolmogorov–Smirnov against scipy.stats' own distribution, 20 000 draws."""
    spread = Spread.from_mapping('gimbal.k2', entry)
    values = spread.quantile(draw([spread], seed=4, indices=range(20000))[:, 0])
    assert stats.kstest(values, reference.cdf).pvalue > 1e-3
    lo, hi = entry.get('bounds', [-math.inf, math.inf])
    assert values.min() >= lo and values.max() <= hi


def test_a_sample_is_the_same_whatever_the_chunking():
    spreads = [Spread.from_mapping('gimbal.I2B', {'distribution': 'normal', 'mean': 1.0,
                                                  'std': 0.1, 'relative': True}),
               Spread.from_mapping('pitch_controller.kp', {'distribution': 'uniform',
                                                           'low': 10.0, 'high': 30.0})]
    nominal = {'gimbal.I2B': 0.8, 'pitch_controller.kp': 20.0}
    whole = sample_values(spreads, nominal, 7, range(100))
    parts = np.concatenate([sample_values(spreads, nominal, 7, range(lo, min(lo + 13, 100)))
                            for lo in range(0, 100, 13)])
    np.testing.assert_array_equal(whole, parts)
    assert np.all((whole[:, 1] >= 10.0) & (whole[:, 1] <= 30.0))
    # Relative: a factor around 1 times the nominal 0.8.
    assert abs(whole[:, 0].mean() / 0.8 - 1.0) < 0.05
    assert not np.array_equal(whole, sample_values(spreads, nominal, 8, range(100)))


@pytest.mark.parametrize('k, n', [(0, 40), (3, 40), (40, 40), (17, 10000)])
def test_the_instability_interval_is_wilsons(k, n):
    want = stats.binomtest(k, n).proportion_ci(method='wilson')
    np.testing.assert_allclose(wilson_interval(k, n), (want.low, want.high), rtol=1e-12,
                               atol=1e-15)


@pytest.mark.parametrize('name, entry, match', [
    ('gimbal.nope', {'distribution': 'normal', 'mean': 1, 'std': 1}, 'cannot be spread'),
    ('gimbal.k2', {'distribution': 'gauss', 'mean': 1, 'std': 1}, 'distribution must be'),
    ('gimbal.k2', {'distribution': 'normal', 'mean': 1}, 'needs mean and std'),
    ('gimbal.k2', {'distribution': 'normal', 'mean': 1, 'std': 0}, 'std must be > 0'),
    ('gimbal.k2', {'distribution': 'normal', 'mean': 0, 'std': 1, 'bounds': [50, 60]},
     'hold none'),
    ('gimbal.k2', {'distribution': 'loguniform', 'low': 0, 'high': 1}, 'low > 0'),
    ('gimbal.k2', {'distribution': 'uniform', 'low': 2, 'high': 1}, 'low < high'),
    ('gimbal.k2', {'distribution': 'uniform', 'low': 'x', 'high': 1}, 'must be a number'),
    ('gimbal.k2', {'distribution': 'uniform', 'low': 0, 'high': 1, 'sigma': 2},
     'unknown key'),
])
def test_a_bad_spread_is_refused_with_its_reason(name, entry, match):
    with pytest.raises(ParameterError, match=match):
        Spread.from_mapping(name, entry)


@pytest.mark.parametrize('text, match', [
    ('campaign: {scenario: scan}\n', 'campaign.samples must be'),
    ('campaign: {scenario: scan, samples: 4, chunks: 2}\n', 'unknown key'),
    ('campaign: {scenario: scan, samples: 4, worst: {metric: bogus}}\n', 'worst.metric'),
    ('campaign: {scenario: scan, samples: 4, metrics: [los_rms_yaw]}\n', 'campaign.metrics'),
    ('campaign: {samples: 4}\nparameters: {gimbal.I9: {distribution: uniform, low: 0, '
     'high: 1}}\n', 'cannot be spread'),
    ('campaign: {samples: 4}\nfaults: [{kind: meltdown, axis: pitch, start: 1}]\n',
     'fault kind'),
    ('campaign: {samples: 4}\nsettings: {}\n', 'unknown section'),
    ('samples: 4\n', 'campaign: section'),
    ('campaign: {scenario: nosuch, samples: 4}\n', 'unknown scenario'),
    ('campaign: {scenario: scan, samples: 4}\nparameters: {sensors.bias.roll: '
     '{distribution: uniform, low: 0, high: 1}}\n', 'has no sensor model'),
    ('campaign: {scenario: scan, samples: 4}\nfaults: [{kind: friction_increase, axis: '
     'pitch, start: 1, value: 2}]\n', 'which has no friction'),
    ('campaign: {scenario: SCENARIO, samples: 4}\nparameters: {roll_controller.kp: '
     '{distribution: uniform, low: 0, high: 1}}\n', 'runs no roll_controller'),
    ('campaign: {scenario: scan, samples: 4}\n--workers 0', '--workers must be >= 1'),
])
def test_a_bad_campaign_file_gets_one_line_naming_the_problem(tmp_path, text, match):
    # A scenario of pitch alone, in a file of its own.
    scenario = tmp_path / 'pitch_only.yaml'
    scenario.write_text('/**/stack:\n  ros__parameters:\n    duration: 1.0\n'
                        '    nodes: [plant, pitch_controller]\n')
    text, _, option = text.replace('SCENARIO', str(scenario)).partition('--workers ')
    extra = ['--workers', option] if option else []
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'montecarlo',
                           str(_spec(tmp_path, text)), '--output', str(tmp_path / 'out'),
                           *extra], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stdout + done.stderr
    assert match in done.stderr and 'Traceback' not in done.stderr
    assert not (tmp_path / 'out').exists()
    assert len(done.stderr.strip().splitlines()) == 1


# --- scheduled faults ------------------------------------------------------------------------

def test_faults_round_trip_through_the_plants_parameters():
    faults = (Fault('dropout', 'pitch', 1.0, 1.5), Fault('gyro_bias', 'roll', 2.0, value=1e-3),
              Fault('torque_limit', 'azimuth', 0.5, 3.0, 2.0),
              Fault('friction_increase', 'pitch', 2.2, 2.6, 3.0))
    assert faults_from_values(faults_as_values(faults)) == faults
    assert faults_from_values(faults_as_values(())) == ()
    schedule = FaultSchedule(faults, 1e-3)
    one, none, inf = [1.0, 1.0, 1.0], [0.0, 0.0, 0.0], math.inf
    assert schedule.at(999) == (one, [2.0, inf, inf], none, one)
    assert schedule.at(1000) == ([1.0, 0.0, 1.0], [2.0, inf, inf], none, one)
    assert schedule.at(2500) == (one, [2.0, inf, inf], [0.0, 0.0, 1e-3], [1.0, 3.0, 1.0])
    assert schedule.at(3000).limit == [inf] * 3 and schedule.at(3000).friction == one


@pytest.mark.parametrize('values, match', [
    ({'faults.kind': ['dropout'], 'faults.axis': ['pitch'], 'faults.start': [1.0],
      'faults.end': [2.0], 'faults.value': [0.0, 1.0]}, 'faults.value has 2 entries'),
    ({'faults.kind': ['dropout'], 'faults.axis': ['yaw'], 'faults.start': [1.0],
      'faults.end': [2.0], 'faults.value': [0.0]}, 'axis must be'),
    ({'faults.kind': ['dropout'], 'faults.axis': ['pitch'], 'faults.start': [2.0],
      'faults.end': [1.0], 'faults.value': [0.0]}, 'start < end'),
    ({'faults.kind': ['torque_limit'], 'faults.axis': ['pitch'], 'faults.start': [1.0],
      'faults.end': [2.0], 'faults.value': [-1.0]}, 'reduced limit'),
])
def test_the_plant_refuses_a_fault_it_cannot_schedule(values, match):
    from conftest import default_values
    from irst_ros.core.plant_config import PlantConfig
    with pytest.raises(ParameterError, match=match):
        PlantConfig.from_values({**default_values(), **values})


# --- the batch closed loop against the core loop ----------------------------------------------

def _core_loop(p, laws, x0, *, dt, steps, substeps, limit, disturbance, faults):
    """The stack's loop written out with the scalar pieces the nodes use."""
    plant, x, state = FastPlant(p, 'paper'), list(x0), [LawState()] * 3
    schedule = FaultSchedule(faults, dt)
    xs, motors = [x], []
    for k in range(steps):
        # Written out here, independently of FaultEffect's helpers.
        gain, fault_limit, bias, _ = schedule.at(k)
        cmd = []
        for j in range(3):
            torque, state[j], _ = control_step(laws[j], state[j], x[j], x[3 + j] + bias[j]
                                               if bias[j] else x[3 + j], dt, p.damping[j],
                                               limit)
            cmd.append(torque * gain[j])
        limits = [min(limit, f) for f in fault_limit]
        motors.append(applied_torque(cmd, (0.0, 0.0, 0.0), limits)[0])
        u, _ = applied_torque(cmd, disturbance[k], limits)
        x = plant.step(x, u, dt, substeps)
        xs.append(x)
    return np.array(xs), np.array(motors)


class _Keep:
    def __init__(self):
        self.x, self.motor = [], []

    def add_state(self, k, x):
        self.x.append(x.copy())

    def add_torque(self, motor, limits):
        self.motor.append(motor.copy())


def test_the_batch_loop_equals_the_core_loop_sample_by_sample(gimbal):
    """Five gimbals, each law kind, saturation, a disturbance and all three fault kinds:
    every state and motor torque of the batch equals the scalar loop's to rounding."""
    rng = np.random.default_rng(5)
    n, steps, dt = 5, 1500, 1e-3
    gimbals = [gimbal.with_values(I2B=gimbal.I2B * f, c2=gimbal.c2 * g)
               for f, g in zip(rng.uniform(0.8, 1.2, n), rng.uniform(0.5, 1.5, n))]
    laws = [[Gains.rate_pi(kp=kp, ki=10.0, rate_setpoint=6.0),
             Gains.position_pd(kp=20.0, kd=kd, ki=5.0, setpoint=0.01),
             Gains.velocity_feedback(k_v=kv, feedforward=0.01)]
            for kp, kd, kv in zip(rng.uniform(5, 15, n), rng.uniform(3, 9, n),
                                  rng.uniform(-1, 0.2, n))]
    limits = rng.uniform(3.0, 8.0, n)      # the azimuth saturates while spinning up
    disturbance = rng.normal(scale=0.2, size=(steps, 3))
    faults = (Fault('dropout', 'pitch', 0.3, 0.4), Fault('gyro_bias', 'roll', 0.5, 1.0, 0.02),
              Fault('torque_limit', 'azimuth', 0.8, value=1.0))
    x0 = np.array([0.0, 0.02, -0.01, 0.0, 0.0, 0.1])
    keep = _Keep()
    closed_loop_run(batch_from(gimbals), [LawBatch.of([ls[j] for ls in laws]) for j in range(3)],
                    x0, dt=dt, steps=steps, substeps=2, torque_limit=limits,
                    disturbance=disturbance, faults=FaultSchedule(faults, dt), observer=keep)
    got_x, got_motor = np.stack(keep.x), np.stack(keep.motor)
    for i in range(n):
        xs, motors = _core_loop(gimbals[i], laws[i], x0, dt=dt, steps=steps, substeps=2,
                                limit=limits[i], disturbance=disturbance, faults=faults)
        np.testing.assert_allclose(got_x[:, :, i], xs, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(got_motor[:, :, i], motors, rtol=1e-10, atol=1e-12)
        assert np.all(motors[300:400, 1] == 0.0) and np.any(motors[:300, 1] != 0.0)
        assert np.abs(motors[800:, 0]).max() <= 1.0 < np.abs(motors[:800, 0]).max()


def test_a_diverging_gimbal_is_stopped_and_timed(gimbal):
    """A destabilising k_v (> c) grows until the rate passes max_rate: that gimbal is
    frozen with its time; its neighbour runs on."""
    laws = [LawBatch.of([Gains.velocity_feedback(k_v=k)] * 2) for k in (0.0, 0.0)]
    laws.insert(1, LawBatch.of([Gains.velocity_feedback(k_v=k) for k in (0.0, 50.0)]))
    x, at = closed_loop_run(batch_from([gimbal, gimbal]), laws,
                            np.array([0, 0, 0, 0, 0.1, 0]), dt=1e-3, steps=3000, substeps=1,
                            torque_limit=np.array([1e4, 1e4]), max_rate=100.0)
    assert math.isnan(at[0]) and 0.0 < at[1] < 3.0
    assert np.all(np.isfinite(x)) and abs(x[4, 1]) <= 100.0 * 1.5


def test_the_metrics_are_what_their_definitions_say():
    """LoopMetrics against the definitions computed directly on a whole trajectory."""
    rng = np.random.default_rng(2)
    steps, dt, n = 400, 0.01, 3
    t = np.arange(steps + 1) * dt
    x = np.zeros((steps + 1, 6, n))
    x[:, 1] = 0.01 * (1 - np.exp(-t / 0.3))[:, None] + rng.normal(scale=1e-4, size=(steps + 1, n))
    x[:, 2] = rng.normal(scale=1e-3, size=(steps + 1, n))
    x[:, 3] = 6.0 + rng.normal(scale=0.01, size=(steps + 1, n))
    motor = rng.uniform(-2.5, 2.5, size=(steps, 3, n))
    limits = np.full((3, n), 2.0)
    metrics = LoopMetrics(steps=steps, dt=dt, setpoints=(np.full(n, 0.01), 0.0),
                          rate_setpoint=np.full(n, 6.0),
                          steps_to={'pitch': (1, np.full(n, 0.01))}, n=n)
    for k in range(steps + 1):
        metrics.add_state(k, x[k])
        if k < steps:
            metrics.add_torque(np.clip(motor[k], -2.0, 2.0), limits)
    got = metrics.result()
    late = slice(steps // 4, None)
    np.testing.assert_allclose(got['los_rms_pitch'],
                               np.sqrt(np.mean((x[late, 1] - 0.01) ** 2, axis=0)), rtol=1e-12)
    np.testing.assert_allclose(got['los_peak_roll'], np.abs(x[late, 2]).max(axis=0))
    np.testing.assert_allclose(got['rate_error_rms_azimuth'],
                               np.sqrt(np.mean((x[late, 3] - 6.0) ** 2, axis=0)), rtol=1e-12)
    np.testing.assert_allclose(got['peak_torque_pitch'], 2.0)
    np.testing.assert_allclose(got['saturation_share'],
                               (np.abs(motor) >= 2.0).mean(axis=(0, 1)), rtol=1e-12)
    for i in range(n):
        # The band: 2 % of the step from the first state to the target.
        outside = np.abs(x[:, 1, i] - 0.01) > 0.02 * abs(0.01 - x[0, 1, i])
        last = np.flatnonzero(outside).max()
        assert last < steps
        assert got['settling_time_pitch'][i] == pytest.approx(t[last] + dt)
    assert np.all(np.isnan(got['settling_time_roll']))


# --- campaigns ------------------------------------------------------------------------------

CAMPAIGN = """\
campaign: {scenario: scan, samples: 48, seed: 11, duration: 1.5, chunk: 16,
           worst: {metric: los_rms_roll, count: 3},
           metrics: [los_rms_pitch, los_rms_roll, peak_torque_roll]}
parameters:
  gimbal.I2B: {distribution: normal, mean: 1.0, std: 0.1, relative: true}
  gimbal.I1C: {distribution: uniform, low: -0.05, high: 0.6}
  roll_controller.kd: {distribution: loguniform, low: 0.3, high: 3.0}
faults:
  - {kind: dropout, axis: pitch, start: 0.6, end: 0.7}
"""


def _results(out: Path) -> dict[str, np.ndarray]:
    with np.load(out / 'samples.npz') as z:
        return {k: z[k] for k in z.files}


@pytest.mark.slow
def test_a_campaign_reports_counts_impossible_draws_and_gives_identical_results_on_dask(
        tmp_path):
    """In-process against a two-worker LocalCluster with another chunking: the same
    per-sample results; impossible inertias (I1C below 0 or beyond the triangle
    inequality) are counted, reasoned and not run; the report, plots and worst list."""
    spec = CampaignSpec.load(_spec(tmp_path, CAMPAIGN))
    report = run_campaign(spec, tmp_path / 'here')
    here = _results(tmp_path / 'here')
    summary = json.loads((tmp_path / 'here' / 'summary.json').read_text())
    invalid = here['status'] == 1
    assert 0 < invalid.sum() < 48 and summary['invalid'] == invalid.sum()
    reasons = json.loads(str(here['reasons']))
    assert set(map(int, reasons)) == set(np.flatnonzero(invalid))
    assert all('I1C' in why or 'triangle' in why for why in reasons.values())
    assert np.all(np.isnan(here['metric.los_rms_pitch'][invalid]))
    assert np.all(np.isfinite(here['metric.los_rms_pitch'][~invalid]))
    text = report.read_text()
    assert 'P(unstable)' in text and 'impossible draws' in text.lower()
    assert '--sample' in text and (tmp_path / 'here' / 'cdf.png').stat().st_size > 1000
    # The report shows the metrics the campaign names; samples.npz holds them all.
    assert '| peak_torque_roll |' in text and '| peak_torque_pitch |' not in text
    assert np.isfinite(here['metric.peak_torque_pitch'][~invalid]).all()
    assert len(summary['worst']) == 3
    rolls = [w['los_rms_roll'] for w in summary['worst']]
    assert rolls == sorted(rolls, reverse=True)
    # The same campaign in chunks of 7 on two worker processes.
    other = CampaignSpec.from_mapping({**spec.as_mapping(),
                                       'campaign': {**spec.as_mapping()['campaign'],
                                                    'chunk': 7}})
    run_campaign(other, tmp_path / 'dask', workers=2)
    there = _results(tmp_path / 'dask')
    for key in here:
        if key != 'reasons':
            np.testing.assert_array_equal(here[key], there[key], err_msg=key)
    assert json.loads(str(there['reasons'])) == reasons


@pytest.fixture(scope='module')
def dask_cluster():
    from distributed import LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    try:
        yield cluster
    finally:
        cluster.close()


@pytest.mark.slow
def test_a_campaign_sent_to_a_running_cluster_gives_the_same_results(tmp_path, dask_cluster):
    """irst montecarlo --scheduler tcp://...: the chunks run on an existing cluster's
    workers, and every per-sample result equals the in-process run's."""
    path = _spec(tmp_path, CAMPAIGN.replace('samples: 48', 'samples: 20'))
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'montecarlo', str(path),
                           '--output', str(tmp_path / 'remote'), '--scheduler',
                           dask_cluster.scheduler_address], cwd=REPO, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f'on the Dask cluster at {dask_cluster.scheduler_address}' in done.stdout
    run_campaign(CampaignSpec.load(path), tmp_path / 'here')
    a, b = _results(tmp_path / 'remote'), _results(tmp_path / 'here')
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    refused = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'montecarlo', str(path),
                              '--output', str(tmp_path / 'nowhere'), '--scheduler',
                              'tcp://127.0.0.1:9'], cwd=REPO, capture_output=True, text=True,
                             timeout=120)
    assert refused.returncode == 2 and 'cannot reach the Dask scheduler' in refused.stderr


@pytest.mark.slow
def test_the_atlas_on_a_cluster_agrees_with_the_atlas_here(dask_cluster, gimbal):
    from distributed import Client

    from irst_ros.analysis.atlas import stability_atlas
    k_v, omega = np.linspace(-0.5, 1.0, 5), np.linspace(0.0, 8.0, 4)
    here = stability_atlas(gimbal, k_v, omega, duration=2.0)
    with Client(dask_cluster) as client:
        there = stability_atlas(gimbal, k_v, omega, duration=2.0, client=client)
    np.testing.assert_array_equal(there.predicted, here.predicted)
    np.testing.assert_allclose(there.simulated, here.simulated, rtol=1e-9, atol=1e-12)


@pytest.mark.slow
def test_a_killed_campaign_resumes_without_recomputing_finished_chunks(tmp_path):
    """SIGKILL once the first chunks are on disk; the rerun keeps them (same files,
    untouched), runs the rest, and the results equal an uninterrupted campaign's."""
    text = CAMPAIGN.replace('samples: 48', 'samples: 96').replace('duration: 1.5',
                                                                  'duration: 1.0')
    path = _spec(tmp_path, text)
    out = tmp_path / 'killed'
    cmd = [sys.executable, '-m', 'irst_ros.cli', 'montecarlo', str(path), '--output', str(out)]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    spec = CampaignSpec.load(path)
    first = [chunk_path(out, *c) for c in spec.chunks()[:2]]
    deadline = time.monotonic() + 120
    while not all(p.exists() for p in first):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, 'no chunk written in 120 s'
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in out.glob('chunks/*.npz')}
    assert len(kept) < len(spec.chunks()), 'the campaign finished before it was killed'
    assert not (out / 'samples.npz').exists()
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f'resuming: {16 * len(kept)} samples on disk' in done.stderr
    for p, stamp in kept.items():
        assert (p.stat().st_ino, p.stat().st_mtime_ns) == stamp
    run_campaign(spec, tmp_path / 'whole')
    a, b = _results(out), _results(tmp_path / 'whole')
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    # Another campaign in the same directory is refused, not mixed in.
    other = _spec(tmp_path, text.replace('seed: 11', 'seed: 12'))
    refused = subprocess.run([*cmd[:4], str(other), '--output', str(out)], cwd=REPO,
                             capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2 and 'holds another campaign' in refused.stderr


@pytest.mark.slow
def test_a_chunk_is_a_pure_function_of_the_campaign_and_its_indices(tmp_path):
    spec = CampaignSpec.load(_spec(tmp_path, CAMPAIGN))
    text = json.dumps(spec.as_mapping(), indent=1, sort_keys=True)
    a, b = run_chunk(text, 10, 14), run_chunk(text, 12, 20)
    for key in ('values', 'status', 'metric.los_rms_roll', 'max_real'):
        np.testing.assert_array_equal(a[key][2:], b[key][:2])


def test_the_campaigns_disturbance_is_the_disturbance_nodes(tmp_path):
    """base_of evaluates the scenario's disturbance on the states' stamps, as the node's
    Lookahead does."""
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.disturbance import DisturbanceConfig, Lookahead
    from irst_ros.scenario import Scenario
    base = base_of(CampaignSpec.load(_spec(tmp_path, CAMPAIGN)))
    scan = Scenario.load('scan')
    cfg = DisturbanceConfig.from_values(parameters_for([defaults_file(), scan.path],
                                                       '/irst/disturbance'))
    ahead = Lookahead(cfg.axes, 1_000_000)
    want = np.array([ahead(k * 1_000_000) for k in range(base.steps)])
    np.testing.assert_array_equal(base.disturbance, want)


def _rerun_worst(tmp_path: Path, scenario: str, text: str
                 ) -> tuple[Path, int, Path, subprocess.CompletedProcess]:
    """Run the campaign ``text`` here, then its worst sample with ``irst up SCENARIO
    --sample`` across real processes; return the campaign, that sample's index, the
    run's directory and the finished run (exit 0 checked)."""
    from rosutil import fresh_domain_id, ros_env
    campaign = tmp_path / 'mc'
    run_campaign(CampaignSpec.load(_spec(tmp_path, text)), campaign)
    worst = json.loads((campaign / 'summary.json').read_text())['worst'][0]['index']
    out = tmp_path / 'up'
    done = subprocess.run([sys.executable, '-m', 'irst_ros.cli', 'up', scenario, '--sample',
                           f'{campaign}:{worst}', '--output', str(out)], cwd=REPO,
                          env=ros_env(fresh_domain_id()), capture_output=True, text=True,
                          timeout=300, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stdout + done.stderr
    return campaign, worst, out, done


# --- a sample in the ROS stack -----------------------------------------------------------------

@pytest.mark.ros
@pytest.mark.slow
def test_a_worst_sample_reruns_in_the_stack_with_the_batch_metrics(tmp_path):
    """The worst sample of a campaign with all three fault kinds, re-run across real
    processes with irst up --sample: the stack's metrics equal the batch's, and the bag
    shows each fault (no pitch torque in the dropout, the roll gyro offset, the azimuth
    torque folded back)."""
    from irst_ros.bag.reader import read_joint_states
    text = """\
campaign: {scenario: scan, samples: 12, seed: 5, duration: 1.5, chunk: 6,
           worst: {metric: los_rms_pitch, count: 2}}
parameters:
  pitch_controller.kp: {distribution: normal, mean: 20.0, std: 4.0, bounds: [5.0, 40.0]}
  torque_limit: {distribution: uniform, low: 15.0, high: 25.0}
faults:
  - {kind: dropout, axis: pitch, start: 0.4, end: 0.5}
  - {kind: torque_limit, axis: azimuth, start: 0.8, value: 4.0}
  - {kind: gyro_bias, axis: roll, start: 1.0, end: 1.3, value: 0.02}
"""
    campaign, worst, out, done = _rerun_worst(tmp_path, 'scan', text)
    spec, index, overrides, batch = load_sample(f'{campaign}:{worst}')
    compared = json.loads((out / 'sample.json').read_text())
    assert compared['index'] == worst and compared['batch'] == pytest.approx(batch, nan_ok=True)
    assert compared['largest_relative_difference'] < 1e-9, done.stdout
    assert 'the stack against the campaign' in done.stdout
    states = read_joint_states(out / 'bag')
    dist = read_joint_states(out / 'bag', '/irst/disturbance')
    measured = read_joint_states(out / 'bag', '/irst/measured/joint_states')
    t, motor = states['t'][:-1], states['effort'][1:] - dist['effort'][:-1]
    assert np.all(motor[(t >= 0.4) & (t < 0.5), 1] == 0.0)
    assert np.any(motor[(t >= 0.3) & (t < 0.4), 1] != 0.0)
    assert np.abs(motor[t >= 0.8, 0]).max() <= 4.0
    offset = measured['x'][:, 5] - states['x'][:, 5]
    window = (states['t'] >= 1.0) & (states['t'] < 1.3)
    np.testing.assert_allclose(offset[window], 0.02, rtol=1e-9)
    assert np.all(offset[~window] == 0.0)
    # A sample of another scenario's campaign, or a bad reference: one line each.
    for args, match in ((['up', 'step', '--sample', f'{campaign}:{worst}'], 'not step'),
                        (['up', 'scan', '--sample', f'{campaign}:99'], 'is not in'),
                        (['up', 'scan', '--sample', 'nowhere'], 'CAMPAIGN_DIR:ID')):
        bad = subprocess.run([sys.executable, '-m', 'irst_ros.cli', *args], cwd=REPO,
                             capture_output=True, text=True, timeout=60)
        assert bad.returncode == 2 and match in bad.stderr, bad.stderr


# --- the stack engine: friction, sensors, a moving base --------------------------------------

@pytest.mark.slow
def test_the_two_engines_agree_on_ideal_hardware(tmp_path):
    """The per-sample stack loop (plain floats, the plant's own integrator) and the
    vectorized batch loop are independent codings of one loop: on the scan with its
    disturbances and a dropout they give the same metrics to rounding."""
    from dataclasses import replace

    from irst_ros.analysis.campaign import _batch_metrics, sample_of, sample_overrides
    from irst_ros.core.stack_loop import run_stack_loop
    spec = CampaignSpec.load(_spec(tmp_path, CAMPAIGN.replace('gimbal.I1C: {distribution: '
                                                              'uniform, low: -0.05, high: 0.6}',
                                                              '')))
    text = json.dumps(spec.as_mapping(), indent=1, sort_keys=True)
    batch = run_chunk(text, 0, 4)
    base = base_of(spec)
    assert base.engine == 'batch'
    values = sample_values(spec.spreads, base.nominal, spec.seed, range(4))
    for i in range(4):
        sample = sample_of(base, sample_overrides(spec, base, values[i], i))
        metrics = _batch_metrics(replace(base), [LawBatch.of([law]) for law in sample.laws])
        gone = run_stack_loop(sample.plant, sample.laws, steps=base.steps,
                              law_limit=sample.law_limit, damping=sample.plant.gimbal.damping,
                              disturbance=base.disturbance, observer=metrics)
        assert math.isnan(gone)
        for name, value in metrics.result().items():
            np.testing.assert_allclose(value[0], batch[f'metric.{name}'][i], rtol=1e-9,
                                       atol=1e-15, err_msg=name)


def test_a_friction_increase_holds_what_the_old_friction_let_slip(gimbal):
    from irst_ros.core.friction import Friction
    from irst_ros.core.servo import ServoPlant
    friction = Friction(coulomb=(0.2, 0.2, 0.2), static=(0.3, 0.3, 0.3))
    torque = [0.0, 0.4, 0.0]              # beyond pitch's breakaway, within twice it
    plant = ServoPlant(gimbal, friction=friction)
    x = [0.0] * 6
    plant.reset(x)
    assert plant.step(x, torque, 1e-3, 4)[4] != 0.0
    plant = ServoPlant(gimbal, friction=friction)
    plant.reset(x)
    plant.set_friction(friction.scaled([1.0, 2.0, 1.0]))
    assert plant.step(x, torque, 1e-3, 4)[4] == 0.0 and plant.stuck[1]
    with pytest.raises(ValueError, match='not add or remove'):
        plant.set_friction(friction.scaled([0.0, 1.0, 1.0]))


@pytest.mark.slow
def test_a_sensor_campaign_draws_each_sample_its_own_noise(tmp_path):
    """On the sensors scenario (the stack engine): every sample gets its own gyro noise
    seed, so with nothing else spread the samples still differ; the noise density
    spread on pitch moves the pitch jitter with it."""
    path = _spec(tmp_path, """\
campaign: {scenario: sensors, samples: 6, seed: 2, duration: 0.6, chunk: 3}
parameters:
  sensors.noise_density.pitch: {distribution: loguniform, low: 1.0e-5, high: 1.0e-3}
""")
    spec = CampaignSpec.load(path)
    assert base_of(spec).engine == 'stack'
    run_campaign(spec, tmp_path / 'mc')
    got = _results(tmp_path / 'mc')
    assert np.all(got['status'] == 0)
    density, jitter = got['values'][:, 0], got['metric.los_rms_pitch']
    assert len(set(got['metric.los_rms_roll'].tolist())) == 6    # own noise each
    # Ten times the noise density lifts the jitter well above the floor the encoder
    # and the gyro bias leave.
    high, low = density > 3e-4, density < 1e-4
    assert high.any() and low.any() and jitter[high].min() > 2 * jitter[low].max()
    _, _, overrides, _ = load_sample(f'{tmp_path / "mc"}:4')
    seeds = {load_sample(f'{tmp_path / "mc"}:{i}')[2]['plant']['sensors.seed']
             for i in range(6)}
    assert len(seeds) == 6 and overrides['plant']['sensors.noise_density'][1] == density[4]


@pytest.mark.ros
@pytest.mark.slow
def test_a_friction_sample_reruns_in_the_stack_to_the_bit(tmp_path):
    """A campaign on the friction scenario (the stack engine) with the azimuth's friction
    spread and a friction_increase fault; its worst sample across real processes gives
    exactly the campaign's metrics: the plant node and the campaign run one loop."""
    text = """\
campaign: {scenario: friction, samples: 4, seed: 9, duration: 3.0, chunk: 2,
           worst: {metric: rate_error_rms_azimuth, count: 1}}
parameters:
  friction.coulomb.azimuth: {distribution: uniform, low: 0.10, high: 0.18}
  friction.static.azimuth: {distribution: uniform, low: 0.20, high: 0.30}
faults:
  - {kind: friction_increase, axis: azimuth, start: 2.0, value: 1.5}
"""
    _, _, out, done = _rerun_worst(tmp_path, 'friction', text)
    compared = json.loads((out / 'sample.json').read_text())
    assert compared['largest_relative_difference'] < 1e-12, done.stdout
    assert compared['stack']['rate_error_rms_azimuth'] > 1e-3     # stick-slip, not tracking
