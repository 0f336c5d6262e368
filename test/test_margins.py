"""Loop margins against closed forms, the closed-loop analysis, python-control, and a
brute-force computation from the state-space matrices (issue 15)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from irst_ros.core.control import Gains
from irst_ros.core.linearize import OperatingPoint, closed_loop, sampled_closed_loop
from irst_ros.core.loops import broken_loop, return_ratio
from irst_ros.core.margins import MARGIN_FIELDS, AxisMargins, Margins, axis_margins, loop_margins
from irst_ros.core.state import AXES

PERIOD = 1e-3
SCAN_OP = OperatingPoint(omega=2 * math.pi)


def case_laws(p, f):
    return [Gains.velocity_feedback(k_v=f * c) for c in p.damping]


def scan_laws():
    """The scan scenario's laws, from its file (the one source of truth)."""
    from irst_ros.analysis.loops import setup_from_scenario
    from irst_ros.scenario import Scenario
    return list(setup_from_scenario(Scenario.load('scan')).laws)


def points(p):
    return [('case II', OperatingPoint(), case_laws(p, 0.5)),
            ('case III', OperatingPoint(), case_laws(p, 1.5)),
            ('scan', SCAN_OP, scan_laws()),
            ('scan, tilted', OperatingPoint(theta=0.3, phi=-0.2, omega=2 * math.pi), scan_laws())]


@pytest.mark.parametrize('f', [0.25, 0.5, 0.8, 1.5])
def test_velocity_feedback_gain_margin_is_c_over_k(gimbal, f):
    """L = -k_v s / (I s^2 + c s + k): -1 is reached at the natural frequency when k_v
    grows by c / k_v (the paper's case I), and Ms = 1 / |1 - k_v/c|."""
    m = axis_margins(gimbal, OperatingPoint(), case_laws(gimbal, f), period=PERIOD)
    for axis, inertia, k in (('pitch', gimbal.pitch_inertia, gimbal.k2),
                             ('roll', gimbal.I1C, gimbal.k3)):
        c = m.continuous[axis]
        assert c.gain_margin_db == pytest.approx(-20 * math.log10(f), abs=1e-6)
        assert c.phase_crossover_rad_s == pytest.approx(math.sqrt(k / inertia), rel=1e-6)
        # |L| peaks at k_v / c: below 1 it never crosses 0 dB.
        assert (c.phase_margin_deg == math.inf) is (f < 1.0)
        assert c.closed_loop_stable is (f < 1.0)
        if f < 1.0:
            assert c.peak_sensitivity == pytest.approx(1 / (1 - f), rel=1e-9)
        else:
            assert math.isnan(c.peak_sensitivity)
        # Sampled at 1 kHz, the margin moves by less than 0.05 dB.
        assert m.sampled[axis].gain_margin_db == pytest.approx(c.gain_margin_db, abs=0.05)
    # Azimuth has no stiffness: its phase crossover is at 0 rad/s, L(0) = -k_v / c.
    az = m.continuous['azimuth']
    assert az.phase_crossover_rad_s == 0.0
    assert az.gain_margin_db == pytest.approx(-20 * math.log10(f), abs=1e-9)


def test_closing_a_broken_loop_gives_the_closed_loop_eigenvalues(gimbal):
    """w = y closes the loop again: the eigenvalues are the monitor's, continuous and sampled."""
    for _, op, laws in points(gimbal):
        want = np.sort_complex(np.linalg.eigvals(closed_loop(gimbal, op, laws).A))
        want_d = np.sort_complex(np.linalg.eigvals(
            sampled_closed_loop(gimbal, op, laws, PERIOD).A))
        for axis in AXES:
            for period, ref in ((None, want), (PERIOD, want_d)):
                loop = broken_loop(gimbal, op, laws, axis, period=period)
                got = np.sort_complex(np.linalg.eigvals(loop.A - loop.B @ loop.C))
                np.testing.assert_allclose(got, ref, atol=1e-8)


def brute_force(loop, lo=1e-2, hi=None, n=120_000):
    """Margins by direct solves on a very fine grid: no eigendecomposition, no root finding."""
    hi = hi or (1e4 if loop.dt is None else 0.999 * math.pi / loop.dt)
    w = np.logspace(math.log10(lo), math.log10(hi), n)
    s = 1j * w if loop.dt is None else np.exp(1j * w * loop.dt)
    n = loop.A.shape[0]
    L = np.concatenate([  # batched solves of (s I - A) x = B, in slices to bound memory
        (loop.C @ np.linalg.solve(si[:, None, None] * np.eye(n) - loop.A,
                                  np.broadcast_to(loop.B, (si.size, *loop.B.shape))))[:, 0, 0]
        for si in np.array_split(s, 20)]) + loop.D[0, 0]
    crossing = np.nonzero(np.diff(np.signbit(np.abs(L) - 1.0)))[0]
    pms = [((math.degrees(np.angle(L[k])) + 360.0) % 360.0 - 180.0, w[k]) for k in crossing]
    S = 1 / (1 + L)
    return pms, float(np.abs(S).max()), float(np.abs(L * S).max())


@pytest.mark.slow
@pytest.mark.parametrize('period', [None, PERIOD])
def test_margins_match_a_brute_force_computation(gimbal, period):
    for name, op, laws in points(gimbal):
        for axis in AXES:
            loop = broken_loop(gimbal, op, laws, axis, period=period)
            m = loop_margins(loop)
            pms, ms, mt = brute_force(loop)
            if pms:
                nearest = min(abs(x[0]) for x in pms)  # of two as near, the negative one
                pm, wgc = min((x for x in pms if abs(x[0]) <= nearest + 0.02),
                              key=lambda x: x[0])
                assert m.phase_margin_deg == pytest.approx(pm, abs=0.05), (name, axis)
                assert m.gain_crossover_rad_s == pytest.approx(wgc, rel=1e-4), (name, axis)
            else:
                assert m.phase_margin_deg == math.inf, (name, axis)
            if m.closed_loop_stable:
                assert m.peak_sensitivity == pytest.approx(ms, rel=1e-4), (name, axis)
                assert m.peak_complementary == pytest.approx(mt, rel=1e-4), (name, axis)


@pytest.mark.slow
def test_margins_match_python_control_on_continuous_loops(gimbal):
    control = pytest.importorskip('control')
    for name, op, laws in points(gimbal):
        for axis in AXES:
            loop = broken_loop(gimbal, op, laws, axis)
            m = loop_margins(loop)
            sys = control.ss(loop.A, loop.B, loop.C, loop.D)
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')
                gm, pm, _, wpc, wgc, _ = control.stability_margins(sys)
                _, dgm, dpm = control.disk_margins(sys, np.logspace(-2, 4, 6000))
                _, pms, _, _, wgcs, _ = control.stability_margins(sys, returnall=True)
            if math.isfinite(pm):
                # python-control breaks a tie (a resonance crossed twice, +-48 deg)
                # either way; ours is the negative one. Either is one of its crossovers.
                assert abs(m.phase_margin_deg) == pytest.approx(abs(pm), abs=1e-3), (name, axis)
                k = int(np.argmin(np.abs(np.asarray(pms) - m.phase_margin_deg)))
                assert m.phase_margin_deg == pytest.approx(pms[k], abs=1e-3), (name, axis)
                assert m.gain_crossover_rad_s == pytest.approx(wgcs[k], rel=1e-5), (name, axis)
            if math.isfinite(gm) and wpc > 0:
                assert m.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=1e-4)
            if m.closed_loop_stable:
                assert m.disk_gain_margin_db == pytest.approx(dgm, abs=0.01), (name, axis)
                assert m.disk_phase_margin_deg == pytest.approx(dpm, abs=0.01), (name, axis)


def test_a_computation_delay_costs_phase_omega_times_delay(gimbal):
    """z^-d is exp(-j w d T) on the unit circle: the crossover stays, the phase margin
    falls by w_gc d T, and the delay margin by d T. At rest, where the axes do not
    interact (the delay is on every axis, so at spin the closed ones change too)."""
    laws = scan_laws()
    rest = OperatingPoint()
    for axis in AXES:
        m0 = loop_margins(broken_loop(gimbal, rest, laws, axis, period=PERIOD))
        for d in (1, 3):
            m = loop_margins(broken_loop(gimbal, rest, laws, axis, period=PERIOD,
                                         delay_periods=d))
            assert m.gain_crossover_rad_s == pytest.approx(m0.gain_crossover_rad_s, rel=1e-6)
            assert m.phase_margin_deg == pytest.approx(
                m0.phase_margin_deg - math.degrees(m0.gain_crossover_rad_s * d * PERIOD),
                abs=1e-4)
            assert m.delay_margin_s == pytest.approx(m0.delay_margin_s - d * PERIOD, abs=1e-6)


def test_a_delay_just_inside_the_delay_margin_is_stable_and_just_outside_is_not(gimbal):
    """The delay margin of the sampled loop, checked by closing it with whole-period
    delays: a gain PD on roll with a small margin, so a few periods cross it."""
    laws = scan_laws()
    laws[2] = Gains.position_pd(kp=400.0, kd=12.0)
    m = loop_margins(broken_loop(gimbal, OperatingPoint(), laws, 'roll', period=PERIOD))
    d_max = m.delay_margin_s / PERIOD
    assert 2 < d_max < 200
    inside = broken_loop(gimbal, OperatingPoint(), laws, 'roll', period=PERIOD,
                         delay_periods=int(math.floor(d_max)))
    outside = broken_loop(gimbal, OperatingPoint(), laws, 'roll', period=PERIOD,
                          delay_periods=int(math.ceil(d_max)))
    radius = [np.abs(np.linalg.eigvals(s.A - s.B @ s.C)).max() for s in (inside, outside)]
    assert radius[0] < 1.0 < radius[1]


def test_the_coupling_at_spin_changes_pitch_and_roll_but_not_at_rest(gimbal):
    laws = scan_laws()
    rest_c = axis_margins(gimbal, OperatingPoint(), laws, period=PERIOD)
    rest_s = axis_margins(gimbal, OperatingPoint(), laws, period=PERIOD, coupled=False)
    spin_c = axis_margins(gimbal, SCAN_OP, laws, period=PERIOD)
    spin_s = axis_margins(gimbal, SCAN_OP, laws, period=PERIOD, coupled=False)
    for axis in ('pitch', 'roll'):
        assert rest_c.continuous[axis].values() == pytest.approx(
            rest_s.continuous[axis].values(), rel=1e-9, nan_ok=True)
        assert abs(spin_c.continuous[axis].phase_margin_deg
                   - spin_s.continuous[axis].phase_margin_deg) > 1.0
    # At rest the 3 x 3 return ratio is diagonal; at spin it is not.
    w = np.logspace(-1, 2, 50)
    for op, coupled in ((OperatingPoint(), False), (SCAN_OP, True)):
        G = return_ratio(gimbal, op, laws).frequency_response(w)
        off = np.abs(G[:, 1, 2]).max() + np.abs(G[:, 2, 1]).max()
        assert bool(off > 1e-3) is coupled


@pytest.mark.parametrize('zeta', [0.2, 0.4, 0.6])
def test_a_second_order_loop_has_its_textbook_margins_to_full_precision(zeta):
    """L = wn^2 / (s (s + 2 zeta wn)), T the standard second-order system: closed forms for
    the crossover, PM, Mt and the -3 dB bandwidth. They hold to 1e-9, not to the grid's
    1.7 % spacing: the crossings and peaks are refined on the exact response."""
    from irst_ros.core.loops import StateSpace
    wn = 10.0
    loop = StateSpace(np.array([[0.0, 1.0], [0.0, -2 * zeta * wn]]), np.array([[0.0], [1.0]]),
                      np.array([[wn ** 2, 0.0]]), np.zeros((1, 1)), None, ('x', 'v'))
    m = loop_margins(loop)
    root = math.sqrt(1 + 4 * zeta ** 4) - 2 * zeta ** 2
    assert m.gain_crossover_rad_s == pytest.approx(wn * math.sqrt(root), rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(
        math.degrees(math.atan(2 * zeta / math.sqrt(root))), abs=1e-7)
    assert m.peak_complementary == pytest.approx(1 / (2 * zeta * math.sqrt(1 - zeta ** 2)),
                                                 rel=1e-9)
    assert m.bandwidth_rad_s == pytest.approx(
        wn * math.sqrt(1 - 2 * zeta ** 2 + math.sqrt(4 * zeta ** 4 - 4 * zeta ** 2 + 2)),
        rel=1e-9)
    assert m.gain_margin_db == math.inf and m.closed_loop_stable


def test_a_loop_without_a_modal_form_is_solved_per_frequency_to_the_same_precision():
    """L = 4 / (s + 1)^2 from a Jordan block (no eigenvector basis: the modal sum cannot be
    used): |L| = 1 at sqrt 3 rad/s with PM 60 deg, T = 4 / (s^2 + 2 s + 5) peaks at 1
    (at sqrt 3) and falls through -3 dB at sqrt 7 rad/s."""
    from irst_ros.core.loops import StateSpace, modal_residues
    A, B = np.array([[-1.0, 1.0], [0.0, -1.0]]), np.array([[0.0], [1.0]])
    C = np.array([[4.0, 0.0]])
    assert modal_residues(A, B, C) is None
    m = loop_margins(StateSpace(A, B, C, np.zeros((1, 1)), None, ('x', 'v')))
    assert m.gain_crossover_rad_s == pytest.approx(math.sqrt(3), rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(60.0, abs=1e-7)
    assert m.bandwidth_rad_s == pytest.approx(math.sqrt(7), rel=1e-9)
    assert m.peak_complementary == pytest.approx(1.0, rel=1e-9)
    assert m.gain_margin_db == math.inf and m.closed_loop_stable


def test_margins_round_trip_through_the_topic_layout(gimbal):
    m = axis_margins(gimbal, SCAN_OP, scan_laws(), period=PERIOD)
    values = m.values()
    assert len(values) == 2 * 3 * len(MARGIN_FIELDS)
    back = AxisMargins.from_values(values, op=SCAN_OP, period=PERIOD, delay_periods=0)
    assert back == m
    with pytest.raises(ValueError, match='figures'):
        Margins.from_values(values[:3])


def test_margins_refuse_a_mimo_loop(gimbal):
    with pytest.raises(ValueError, match='SISO'):
        loop_margins(return_ratio(gimbal, OperatingPoint(), scan_laws()))
    with pytest.raises(ValueError, match='delay'):
        broken_loop(gimbal, OperatingPoint(), scan_laws(), 'pitch', delay_periods=1)
    with pytest.raises(ValueError, match='axis'):
        broken_loop(gimbal, OperatingPoint(), scan_laws(), 'yaw')


def test_the_gate_refuses_a_stable_but_fragile_gain_with_its_margins(gimbal):
    from irst_ros.core.stability import gate
    laws = case_laws(gimbal, 0.5)
    fragile = [laws[0], Gains.velocity_feedback(k_v=0.75 * gimbal.c2), laws[2]]  # 2.5 dB
    assert gate(gimbal, OperatingPoint(), fragile, PERIOD) is None          # floors off
    reason = gate(gimbal, OperatingPoint(), fragile, PERIOD, min_gain_margin_db=4.0)
    assert reason is not None and 'fragile: the pitch loop has GM 2.5 dB' in reason, reason
    assert gate(gimbal, OperatingPoint(), laws, PERIOD, min_gain_margin_db=4.0) is None
    # Phase margin floor on the scan's laws: roll has 64.5 deg sampled.
    scan = scan_laws()
    assert gate(gimbal, SCAN_OP, scan, PERIOD, min_phase_margin_deg=60.0) is None
    reason = gate(gimbal, SCAN_OP, scan, PERIOD, min_phase_margin_deg=70.0)
    assert reason is not None and 'the roll loop has' in reason and 'PM 64.5 deg' in reason


def test_open_loop_axes_have_no_margins_to_lose(gimbal):
    """fig2's laws: every axis open loop (k_v = 0, a feed-forward torque): L = 0."""
    laws = [Gains.velocity_feedback(k_v=0.0, feedforward=10.0),
            Gains.velocity_feedback(k_v=0.0), Gains.velocity_feedback(k_v=0.0)]
    for op in (OperatingPoint(), OperatingPoint(theta=0.5, omega=3.0)):
        m = axis_margins(gimbal, op, laws, period=PERIOD)
        for kind in (m.continuous, m.sampled):
            for axis in AXES:
                assert kind[axis].gain_margin_db == math.inf
                assert kind[axis].phase_margin_deg == math.inf


def test_a_bag_s_recorded_gain_changes_are_in_its_loops(monkeypatch, tmp_path):
    """irst analyze --loops: the scenario's laws with the bag's /parameter_events on top,
    at the operating point of the bag's last quarter."""
    import irst_ros.analysis.loops as loops
    import irst_ros.bag.reader as reader
    from irst_ros.scenario import Scenario
    t = np.arange(1000) * 1e-3
    x = np.zeros((1000, 6))
    x[:, 1] = np.where(t >= 0.75, 0.02, 0.5)   # only the last quarter counts
    monkeypatch.setattr(loops, 'recorded_gain_changes',
                        lambda bag, namespace=None: {'pitch_controller': {'k_v': 0.3}})
    monkeypatch.setattr(reader, 'read_joint_states',
                        lambda bag, namespace=None: {'t': t, 'x': x})
    setup = loops.setup_from_bag(tmp_path, Scenario.load('case2'))
    assert setup.op == OperatingPoint(theta=0.02, phi=0.0, omega=0.0)
    assert setup.laws[1].k_v == 0.3 and setup.laws[2].k_v == 0.05
    pitch = loops.margins_of(setup).continuous['pitch']
    assert pitch.gain_margin_db == pytest.approx(20 * math.log10(0.4 / 0.3), abs=1e-6)


def test_the_six_loops_from_the_input_sensitivity_equal_each_loop_built_alone(gimbal):
    """axis_margins reads every loop off S = (I + G)^-1 of one closed loop; each loop
    opened on its own must give the same figures."""
    for _, op, laws in points(gimbal):
        for delay in (0, 2):
            fast = axis_margins(gimbal, op, laws, period=PERIOD, delay_periods=delay)
            for kind, period, d in (('continuous', None, 0), ('sampled', PERIOD, delay)):
                for axis in AXES:
                    alone = loop_margins(broken_loop(gimbal, op, laws, axis, period=period,
                                                     delay_periods=d))
                    assert getattr(fast, kind)[axis].values() == pytest.approx(
                        alone.values(), rel=1e-6, abs=1e-9, nan_ok=True), (op, kind, axis)


def test_a_stack_of_loops_decomposes_as_each_loop_alone(gimbal):
    """The continuous and the sampled closed loop go through one eigendecomposition
    when they have one size; the modal form of each must be its own."""
    from irst_ros.core.loops import modal_residues
    rng = np.random.default_rng(7)
    A, B, C = rng.normal(size=(2, 5, 5)), rng.normal(size=(2, 5, 3)), rng.normal(size=(2, 3, 5))
    lam, residue = modal_residues(A, B, C)
    assert lam.shape == (2, 5) and residue.shape == (2, 3, 3, 5)
    for k in range(2):
        lam_k, residue_k = modal_residues(A[k], B[k], C[k])
        order, order_k = np.argsort(lam[k], kind='stable'), np.argsort(lam_k, kind='stable')
        np.testing.assert_allclose(lam[k][order], lam_k[order_k], rtol=1e-12)
        np.testing.assert_allclose(residue[k][..., order], residue_k[..., order_k],
                                   rtol=1e-9, atol=1e-12)
        # ... and it is the transfer function: C (sI - A)^-1 B at one s.
        s = 0.3 + 2.0j
        direct = C[k] @ np.linalg.solve(s * np.eye(5) - A[k], B[k])
        np.testing.assert_allclose((residue[k] / (s - lam[k])).sum(axis=-1), direct,
                                   rtol=1e-9)


def test_the_hardware_lags_enter_the_loop_as_the_product_they_are(gimbal):
    """Decoupled pitch under velocity feedback: a motor lag multiplies the continuous L
    by 1/(1 + s/w_m), a gyro lag by 1/(1 + s/w_g); sampled, the gyro's own filter and
    delay multiply the sampled L by (1 - a)/(1 - a/z) z^-d. And the motor inside the
    hold agrees with scipy's zero-order hold of the augmented plant."""
    from scipy.signal import cont2discrete

    from irst_ros.core.loops import LoopHardware
    op = OperatingPoint(omega=0.0)
    laws = case_laws(gimbal, 0.5)
    omega = np.logspace(-1, 3, 60)
    bare = broken_loop(gimbal, op, laws, 'pitch', coupled=False).siso_response(omega)
    f_m, f_g = 40.0, 25.0
    for hardware, lag in (
            (LoopHardware(motor_bandwidth_hz=(0.0, f_m, 0.0)),
             1 / (1 + 1j * omega / (2 * np.pi * f_m))),
            (LoopHardware(gyro_bandwidth_hz=(0.0, f_g, 0.0)),
             1 / (1 + 1j * omega / (2 * np.pi * f_g)))):
        got = broken_loop(gimbal, op, laws, 'pitch', coupled=False,
                          hardware=hardware).siso_response(omega)
        np.testing.assert_allclose(got, bare * lag, rtol=1e-9)
    d, a = 2, math.exp(-2 * math.pi * f_g * PERIOD)
    z = np.exp(1j * omega * PERIOD)
    bare_s = broken_loop(gimbal, op, laws, 'pitch', coupled=False,
                         period=PERIOD).siso_response(omega)
    got = broken_loop(gimbal, op, laws, 'pitch', coupled=False, period=PERIOD,
                      hardware=LoopHardware(gyro_bandwidth_hz=(0.0, f_g, 0.0),
                                            gyro_delay_periods=d)).siso_response(omega)
    np.testing.assert_allclose(got, bare_s * (1 - a) / (1 - a / z) * z ** -d, rtol=1e-9)
    # Motor inside the hold: pitch alone is I q'' + c q' + k q = tau, tau' = w (u - tau),
    # and the law's torque k_v q' (eq 30), L = -G_wy; scipy's ZOH of that, at z.
    inertia = gimbal.I2B + gimbal.I2C
    w = 2 * np.pi * f_m
    A = np.array([[0, 1, 0], [-gimbal.k2 / inertia, -gimbal.c2 / inertia, 1 / inertia],
                  [0, 0, -w]])
    B, C = np.array([[0.0], [0.0], [w]]), np.array([[0.0, laws[1].k_v, 0.0]])
    Ad, Bd, Cd, _, _ = cont2discrete((A, B, C, np.zeros((1, 1))), PERIOD, method='zoh')
    expected = np.array([(-Cd @ np.linalg.solve(zk * np.eye(3) - Ad, Bd))[0, 0] for zk in z])
    got = broken_loop(gimbal, op, laws, 'pitch', coupled=False, period=PERIOD,
                      hardware=LoopHardware(motor_bandwidth_hz=(0.0, f_m, 0.0))
                      ).siso_response(omega)
    np.testing.assert_allclose(got, expected, rtol=1e-8)
    # On the scan's loops a gyro lag and delay cost phase at crossover: the margins see
    # it. Less than w_gc (1/w_g + d T), which all of the loop lagged would cost: the
    # PD laws' angle comes from the encoder, undelayed.
    plain = axis_margins(gimbal, SCAN_OP, scan_laws(), period=PERIOD)
    lagged = axis_margins(gimbal, SCAN_OP, scan_laws(), period=PERIOD,
                          hardware=LoopHardware(gyro_bandwidth_hz=(f_g,) * 3,
                                                gyro_delay_periods=d))
    for axis in AXES:
        before, after = plain.sampled[axis], lagged.sampled[axis]
        loss = math.degrees(before.gain_crossover_rad_s * (1 / (2 * math.pi * f_g) + d * PERIOD))
        assert 0.2 * loss < before.phase_margin_deg - after.phase_margin_deg < loss, axis


def test_the_gain_gate_judges_the_loop_with_the_plants_hardware(gimbal):
    """A phase-margin floor the ideal scan loops clear is refused once a gyro lag and
    delay eat into roll's margin; and the plan hands the gates the plant's hardware."""
    from irst_ros.core.loops import LoopHardware
    from irst_ros.core.stability import gate
    from irst_ros.scenario import Scenario, plan
    floor = 62.0
    assert gate(gimbal, SCAN_OP, scan_laws(), PERIOD, min_phase_margin_deg=floor) is None
    lagged = LoopHardware(gyro_bandwidth_hz=(25.0,) * 3, gyro_delay_periods=2)
    reason = gate(gimbal, SCAN_OP, scan_laws(), PERIOD, min_phase_margin_deg=floor,
                  hardware=lagged)
    assert reason is not None and 'the roll loop' in reason
    nodes = {n.label: n.overrides for n in plan(Scenario.load('sensors')).nodes}
    for label in ('pitch_controller', 'stability_monitor'):
        assert nodes[label]['hardware.gyro_delay_periods'] == 1
