"""The batch integrator, its growth-rate fit, and the stability atlas built on them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import default_gimbal
from irst_ros.analysis.atlas import plot_atlas, stability_atlas
from irst_ros.core.batch import BatchPlant, GimbalBatch, batch_from, growth_rate
from irst_ros.core.fast import FastPlant
from irst_ros.core.metrics import LatencyHistogram
from irst_ros.errors import ParameterError


@pytest.mark.parametrize('model, paper_kernel', [('paper', True), ('paper', False),
                                                 ('exact', True)])
def test_batch_equals_the_scalar_plant_gimbal_by_gimbal(model, paper_kernel):
    """The restated paper kernel and the general one (eom.terms alone) both agree with
    the scalar plant: a term changed in eom.terms and not in the paper kernel fails."""
    p = default_gimbal()
    rng = np.random.default_rng(3)
    n = 40
    batch = GimbalBatch.broadcast(p, n, k2=rng.uniform(0.5, 10.0, n),
                                  I1C=rng.uniform(0.05, 0.2, n))
    # Large rates too: the paper path's small-angle sine must hand over to numpy's.
    x = rng.normal(size=(6, n)) * np.array([[1], [1], [1], [3], [300], [3]])
    u = rng.normal(size=(3, n))
    got = BatchPlant(batch, model, paper_kernel=paper_kernel).integrate_period(
        x, u, 1e-3, 4)
    for i in range(n):
        want = FastPlant(batch.gimbal(i), model).integrate_period(x[:, i], u[:, i], 1e-3, 4)
        np.testing.assert_allclose(got[:, i], want, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize('rate', [0.1, 3.0, 30.0, 300.0, 5000.0])
def test_each_stage_sine_tier_equals_the_scalar_plant(rate):
    # The block's largest stage offset of q2 picks the series (|d| <= 1e-3, 5e-3, 0.25)
    # or numpy's sine; the angles include +-pi/2, +-pi and several turns.
    p = default_gimbal()
    n = 12
    x = np.zeros((6, n))
    x[1] = [0.0, np.pi / 2, -np.pi / 2, np.pi, -np.pi, 3.0, -3.0, 20.0, 1e-9, 0.7, -2.2, 1.5]
    x[3:6] = np.random.default_rng(5).uniform(-rate, rate, (3, n))
    u = np.ones((3, n))
    got = BatchPlant(GimbalBatch.broadcast(p, n)).integrate_period(x, u, 1e-3, 1)
    for i in range(n):
        want = FastPlant(p).integrate_period(x[:, i], u[:, i], 1e-3, 1)
        np.testing.assert_allclose(got[:, i], want, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize('largest', [1e-3, 5e-3, 0.25, 2.0])
def test_the_stage_sines_are_accurate_to_rounding(largest):
    from irst_ros.core.batch import _sincos, _sincos_small
    d = np.linspace(-largest, largest, 10001)
    sin, cos = _sincos_small(d)
    # Absolute error is what counts: the stage's sine is sin q cos d + cos q sin d.
    np.testing.assert_allclose(sin, np.sin(d), rtol=0, atol=2e-16)
    np.testing.assert_allclose(cos, np.cos(d), rtol=0, atol=2e-16)
    q = np.linspace(-50.0, 50.0, 100001)
    sin, cos = _sincos(q)
    np.testing.assert_allclose(sin, np.sin(q), rtol=0, atol=1e-15)
    np.testing.assert_allclose(cos, np.cos(q), rtol=0, atol=1e-15)


def test_batch_splits_into_blocks_without_seams(monkeypatch):
    import irst_ros.core.batch as batch_module
    p = default_gimbal()
    x = np.random.default_rng(4).normal(size=(6, 10))
    u = np.ones((3, 10))
    whole = BatchPlant(GimbalBatch.broadcast(p, 10)).integrate_period(x, u, 1e-3, 2)
    monkeypatch.setattr(batch_module, 'BLOCK', 3)
    blocks = BatchPlant(GimbalBatch.broadcast(p, 10)).integrate_period(x, u, 1e-3, 2)
    np.testing.assert_array_equal(whole, blocks)


def test_a_bad_gimbal_in_a_batch_is_named():
    p = default_gimbal()
    with pytest.raises(ParameterError, match='I1B'):
        GimbalBatch.broadcast(p, 3, I1B=[0.4, -1.0, 0.4])
    with pytest.raises(ValueError, match='unknown gimbal parameter'):
        GimbalBatch.broadcast(p, 3, I9Z=[1.0, 1.0, 1.0])
    assert batch_from([p, p]).gimbal(1) == p


def test_growth_rate_recovers_an_envelope():
    t = np.linspace(0.0, 10.0, 2001)
    sigma = np.array([-0.3, 0.0, 0.2])
    w = 2.5
    q = np.exp(np.outer(t, sigma)) * np.cos(w * t)[:, None]
    qd = np.gradient(q, t, axis=0)
    amplitude = np.sqrt(q ** 2 + (qd / w) ** 2)
    np.testing.assert_allclose(growth_rate(t, amplitude), sigma, atol=5e-3)


@pytest.mark.slow
def test_atlas_simulation_agrees_with_the_linearized_prediction(tmp_path):
    p = default_gimbal()
    atlas = stability_atlas(p, np.linspace(-0.5, 1.2, 5), np.array([0.0, 6.0]),
                            duration=10.0)
    # Case II (k < c2) decays, case III (k > c2) grows at Omega = 0, as eq 33 says.
    assert np.all(atlas.predicted[0, atlas.k_v < p.c2 - 0.1] < 0)
    assert np.all(atlas.predicted[0, atlas.k_v > p.c2 + 0.1] > 0)
    # The fit over 5 s of a sum of modes: close where one mode dominates, looser where
    # two modes decay at nearly the same rate and beat.
    assert np.median(np.abs(atlas.simulated - atlas.predicted)) < 0.01
    assert atlas.agreement < 0.05
    assert np.array_equal(np.sign(atlas.predicted), np.sign(atlas.simulated))
    png = plot_atlas(atlas, tmp_path / 'atlas.png')
    assert png.stat().st_size > 10_000


def test_latency_histogram_percentiles():
    h = LatencyHistogram(limit=0.01)
    for us in range(1, 1001):  # 1 .. 1000 us
        h.add(us * 1e-6 - 0.5e-6)
    assert h.percentile(50) == pytest.approx(500e-6)
    assert h.percentile(99) == pytest.approx(990e-6)
    h.add(1.0)
    assert h.overflow == 1 and h.max == 1.0 and math.isinf(h.percentile(100))
    assert math.isnan(LatencyHistogram().percentile(50))


def test_the_paper_kernel_is_the_terms_of_eq_13_collected():
    """eom.paper_kernel (the scalar plant's and the batch's paper-model RK4) gives
    eom.terms' accelerations, on floats and on arrays of gimbals, over wide states."""
    from math import cos, sin

    from irst_ros.core.eom import paper_kernel, terms
    rng = np.random.default_rng(7)
    n = 500
    base = default_gimbal()
    groups = (('I3A',), ('I1B', 'I2B', 'I3B'), ('I1C', 'I2C', 'I3C'), ('c1',), ('c2',),
              ('c3',), ('k2',), ('k3',))      # a body's moments scale together
    batch = batch_from([base.with_values(**{k: getattr(base, k) * f
                                            for names, f in zip(groups, rng.uniform(0.5, 2.0, 8))
                                            for k in names}) for _ in range(n)])
    q2, q3 = rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n)
    w = rng.uniform(-10.0, 10.0, (3, n))
    u = rng.uniform(-20.0, 20.0, (3, n))
    want = terms(batch, q2, q3, *w, *u, np.sin(q2), np.cos(q2))[17:20]
    got = paper_kernel(batch)(q2, q3, *w, *u, np.sin(q2), np.cos(q2))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    for i in range(0, n, 50):   # and one gimbal on Python floats, as the plant node runs it
        g, args = batch.gimbal(i), (q2[i], q3[i], *w[:, i], *u[:, i])
        want_i = terms(g, *args, sin(q2[i]), cos(q2[i]))[17:20]
        got_i = paper_kernel(g)(*(float(a) for a in args), sin(q2[i]), cos(q2[i]))
        assert all(isinstance(a, float) for a in got_i)
        np.testing.assert_allclose(got_i, want_i, rtol=1e-12, atol=1e-12)
