"""The core API refuses the calls that used to go silently wrong (issue 17's list)."""

from __future__ import annotations

import numpy as np
import pytest

from irst_ros.core.batch import BatchPlant, GimbalBatch, velocity_feedback_run
from irst_ros.core.control import Gains
from irst_ros.core.linearize import OperatingPoint
from irst_ros.core.params import GimbalParams
from irst_ros.core.stability import VERDICTS, analyse
from irst_ros.errors import ParameterError

DESIGN = dict(I3A=2.0, I1B=0.40, I2B=0.50, I3B=0.45, I1C=0.10, I2C=0.30, I3C=0.30,
              c1=0.5, c2=0.4, c3=0.1, k2=5.0, k3=2.0)
"""DESIGN.md's gimbal, written out: what config/gimbal.yaml must hold."""


def test_default_gimbal_is_the_design_one_from_the_config():
    assert GimbalParams.default() == GimbalParams(**DESIGN)


def test_operating_point_is_keyword_only():
    with pytest.raises(TypeError):
        OperatingPoint(6.283)   # once a 360 deg pitch at rest, not a 1 Hz scan
    assert OperatingPoint(omega=6.283).theta == 0.0


def test_numpy_scalars_are_numbers_and_bools_are_not():
    p = GimbalParams(**{**DESIGN, 'I3A': np.float32(2.0), 'k2': np.int64(5)})
    assert p.I3A == 2.0 and type(p.I3A) is float and p.k2 == 5.0
    assert Gains.velocity_feedback(k_v=np.float64(0.2)).k_v == 0.2
    for flag in (True, np.bool_(True)):
        with pytest.raises(ParameterError, match='must be a number'):
            GimbalParams(**{**DESIGN, 'c1': flag})


def test_three_gimbals_with_per_axis_gains_are_refused_not_broadcast(gimbal):
    batch = GimbalBatch.broadcast(gimbal, 3)
    x0 = np.zeros((6, 3))
    x0[1] = 0.05
    per_axis = 0.5 * np.array(gimbal.damping)   # (3,): would broadcast over the gimbals
    with pytest.raises(ParameterError, match=r'k_v must have shape \(3, 3\)'):
        velocity_feedback_run(batch, per_axis, x0, rate_hz=1000.0, duration=0.01, substeps=1)
    with pytest.raises(ParameterError, match=r'x0 must have shape \(6, 3\)'):
        velocity_feedback_run(batch, np.repeat(per_axis[:, None], 3, axis=1), x0[:, :2],
                              rate_hz=1000.0, duration=0.01, substeps=1)
    t, x = velocity_feedback_run(batch, np.repeat(per_axis[:, None], 3, axis=1), x0,
                                 rate_hz=1000.0, duration=0.01, substeps=1)
    assert x.shape == (11, 6, 3)
    with pytest.raises(ParameterError, match=r'u of shape \(3, 3\)'):
        BatchPlant(batch).integrate_period(x0, np.zeros(3), 1e-3, 1)


def test_analyse_without_a_period_is_the_continuous_analysis(gimbal):
    laws = [Gains.velocity_feedback(k_v=0.5 * c) for c in gimbal.damping]
    op = OperatingPoint(omega=6.283)
    continuous, sampled = analyse(gimbal, op, laws), analyse(gimbal, op, laws, period=1e-3)
    np.testing.assert_array_equal(continuous.eigenvalues, sampled.eigenvalues)
    assert continuous.verdict == sampled.verdict == 'asymptotically stable'
    assert np.isnan(continuous.sampled_max_rate) and np.isfinite(sampled.sampled_max_rate)
    with pytest.raises(ParameterError, match='period must be > 0'):
        analyse(gimbal, op, laws, period=0.0)


@pytest.mark.parametrize('excess, case, verdict', [
    (0.0, 'I', 'marginally stable'),
    (1e-12, 'I', 'marginally stable'),     # rounding: within the one tolerance
    (1e-7, 'III', 'unstable'),            # once case I by one tolerance, unstable by the other
    (-1e-7, 'II', 'asymptotically stable')])
def test_case_and_verdict_share_one_tolerance(gimbal, excess, case, verdict):
    laws = [Gains.velocity_feedback(k_v=c * (1.0 + excess)) for c in gimbal.damping]
    report = analyse(gimbal, OperatingPoint(), laws, period=1e-3)
    assert report.cases == (case,) * 3
    assert report.verdict == verdict and report.verdict in VERDICTS


def test_the_readme_python_example_runs():
    import re
    import subprocess
    import sys
    from pathlib import Path
    readme = (Path(__file__).resolve().parent.parent / 'README.md').read_text()
    section = readme.split('## Using it from Python', 1)[1]
    code = re.search(r'```python\n(.*?)```', section, re.S).group(1)
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith('asymptotically stable: max real part -0.09091 1/s')
    assert lines[1].startswith('GM 11.3 dB')


def test_the_accelerations_are_where_the_fast_paths_read_them():
    from irst_ros.core.eom import TERMS
    assert TERMS[17:20] == ('a1', 'a2', 'a3')   # FastPlant and BatchPlant index them


def test_the_gimbal_comes_first_everywhere_and_a_state_there_is_refused(gimbal):
    """One argument order across the core: the gimbal, then what it is evaluated at."""
    from irst_ros.core.dynamics import accelerations, state_derivative, total_energy
    x, u = np.array([0.0, 0.3, -0.1, 1.0, 0.2, 0.0]), np.zeros(3)
    assert state_derivative(gimbal, x, u).shape == (6,)
    assert np.isfinite(total_energy(gimbal, x))
    with pytest.raises(ParameterError, match='the gimbal comes first'):
        accelerations(x, u, gimbal)   # the order before issue 17
