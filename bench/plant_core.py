"""Plant core: one RK4 step of eq 13 from Python, the batch integrator, and both
against scipy's solve_ivp on the same problem (paper fig 2, q2(0) = 30 deg)."""

from __future__ import annotations

import math
import time

import numpy as np

from common import Row

NAME = 'plant_core'


def _best(fn, repeat: int, number: int) -> float:
    """Best time per call (s) over ``repeat`` rounds of ``number`` calls."""
    best = float('inf')
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - start) / number)
    return best


def _fig2():  # type: ignore[no-untyped-def]
    from irst_ros.config import config_dir, defaults_file, parameters_for
    from irst_ros.core.params import GimbalParams
    values = parameters_for([defaults_file(), config_dir() / 'scenarios' / 'fig2.yaml'],
                            '/irst/plant')
    p = GimbalParams.from_mapping({k: v for k, v in values.items() if k.startswith('gimbal.')})
    x0 = np.array([0.0, math.radians(30.0), 0.0, 0.0, 0.0, 0.0])
    u = np.array([10.0, 0.0, 0.0])  # M_A = 10 N*m, open loop (fig 2)
    return p, x0, u


def run(quick: bool = False) -> list[Row]:
    from scipy.integrate import solve_ivp

    from irst_ros.core.batch import BatchPlant, GimbalBatch
    from irst_ros.core.dynamics import state_derivative
    from irst_ros.core.fast import FastPlant
    from irst_ros.core.integrate import integrate_period

    p, x0, u = _fig2()
    rows = []
    dt, substeps = 1e-3, 4
    fast = FastPlant(p)
    number = 2000 if quick else 20000
    t_fast = _best(lambda: fast.integrate_period(x0, u, dt, 1), 5, number)
    t_naive = _best(lambda: integrate_period(x0, u, dt, 1, p), 5, max(number // 10, 100))
    rows.append(Row(NAME, 'one RK4 step, scalar (FastPlant)', 1e6 * t_fast, 'us',
                    'numpy reference (dynamics.py)', 1e6 * t_naive, '<= 10 us',
                    t_fast <= 10e-6))

    # Accuracy on the same problem: 10 s of fig 2 against DOP853 at rtol 1e-13.
    duration = 10.0
    ref = solve_ivp(lambda t, x: state_derivative(p, x, u), (0, duration), x0,
                    method='DOP853', rtol=1e-13, atol=1e-15).y[:, -1]
    start = time.perf_counter()
    x = x0.copy()
    for _ in range(int(round(duration / dt))):
        x = fast.integrate_period(x, u, dt, substeps)
    t_run = time.perf_counter() - start
    err_fast = float(np.abs(x[:3] - ref[:3]).max())
    for method, rtol in (('RK45', 1e-3), ('DOP853', 1e-10)):
        start = time.perf_counter()
        sol = solve_ivp(lambda t, x: state_derivative(p, x, u), (0, duration), x0,
                        method=method, rtol=rtol, atol=rtol * 1e-3)
        t_ivp = time.perf_counter() - start
        err = float(np.abs(sol.y[:3, -1] - ref[:3]).max())
        rows.append(Row(NAME, f'fig 2, 10 s: FastPlant 1 kHz x {substeps} substeps, wall',
                        t_run, 's', f'solve_ivp {method} rtol {rtol:g}, wall', t_ivp,
                        note=f'angle error vs DOP853 rtol 1e-13: FastPlant {err_fast:.1e} '
                             f'rad, solve_ivp {method} {err:.1e} rad'))

    # Friction (issue 16): one control period of the plant as the node steps it, ideal
    # and with Coulomb/Stribeck friction on every axis, sliding and stuck.
    from irst_ros.core.friction import Friction
    from irst_ros.core.servo import ServoPlant
    friction = Friction(coulomb=(0.3, 0.2, 0.05), static=(0.5, 0.3, 0.08),
                        stribeck_velocity=(0.01, 0.01, 0.01))
    moving = [0.0, 0.3, 0.1, 6.0, 0.5, -0.4]
    t_ideal = _best(lambda: fast.step(moving, u, dt, substeps), 5, number // 4)
    sliding = ServoPlant(p, friction=friction)
    t_sliding = _best(lambda: sliding.step(moving, u, dt, substeps), 5, number // 4)
    held = ServoPlant(p, friction=friction)
    at_rest = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    small = [0.2, 0.1, 0.05]   # below every breakaway torque: all three stay stuck
    t_stuck = _best(lambda: held.step(at_rest, small, dt, substeps), 5, number // 4)
    rows.append(Row(NAME, f'plant period (1 kHz x {substeps} substeps), friction on every '
                    'axis, all sliding', 1e6 * t_sliding, 'us', 'ideal plant, same run',
                    1e6 * t_ideal))
    rows.append(Row(NAME, 'plant period, friction on every axis, all stuck', 1e6 * t_stuck,
                    'us', 'ideal plant, same run', 1e6 * t_ideal))
    from irst_ros.core.base import BaseMotion
    from irst_ros.core.motor import Motor
    from irst_ros.core.sensors import SensorModel, Sensors
    base = BaseMotion(amplitude=(0.0873, 0.0349, 0.0175), frequency_hz=(0.1, 0.14, 0.08),
                      sea_rms=(0.02, 0.01, 0.005), sea_seed=5)
    motor = Motor(torque_constant=(2.0, 1.5, 0.5), current_limit=(10.0, 10.0, 10.0),
                  bandwidth_hz=(500.0, 500.0, 500.0))
    on_base = ServoPlant(p, base=base)
    clock = [0.0]

    def stepped(plant):  # type: ignore[no-untyped-def]
        def run() -> None:
            clock[0] += dt
            plant.step(moving, u, dt, substeps, t0=clock[0])
        return run
    t_base = _best(stepped(on_base), 5, number // 8)
    every = ServoPlant(p, friction=friction, base=base, motor=motor)
    t_every = _best(stepped(every), 5, number // 8)
    sensors = SensorModel(Sensors(enabled=True, noise_density=(1e-4,) * 3,
                                  bias_walk=(1e-5,) * 3, bandwidth_hz=(100.0,) * 3,
                                  delay_periods=1, counts_per_rev=(65536.0,) * 3), dt)
    t_sensors = _best(lambda: sensors.read(moving), 5, number // 4)
    rows.append(Row(NAME, 'plant period, moving base (sines and a sea on three axes)',
                    1e6 * t_base, 'us', 'ideal plant, same run', 1e6 * t_ideal))
    rows.append(Row(NAME, 'plant period, every model on: friction sliding on every axis, '
                    'motor with current limit and 500 Hz current loop, moving base',
                    1e6 * t_every, 'us', 'ideal plant, same run', 1e6 * t_ideal))
    rows.append(Row(NAME, 'sensor readings of one period (gyro noise, bias walk, lag, delay; '
                    'encoder)', 1e6 * t_sensors, 'us', 'ideal plant period, same run',
                    1e6 * t_ideal))

    # Batch: many gimbals (pitch stiffness swept), one RK4 step per 1 ms period.
    n = 16384 if quick else 65536
    batch = GimbalBatch.broadcast(p, n, k2=np.linspace(0.5, 10.0, n))
    plant = BatchPlant(batch)
    xb = np.repeat(x0[:, None], n, axis=1)
    ub = np.repeat(u[:, None], n, axis=1)
    steps = 20 if quick else 50
    start = time.perf_counter()
    for _ in range(steps):
        xb = plant.integrate_period(xb, ub, dt, 1)
    rate = n * steps / (time.perf_counter() - start)
    single = 1.0 / t_fast
    rows.append(Row(NAME, f'batch RK4, {n} gimbals (paper model)', rate / 1e6,
                    'M gimbal-steps/s', 'FastPlant, one gimbal', single / 1e6,
                    '>= 10 M gimbal-steps/s', rate >= 10e6))
    # The same paper model through the general kernel (eom.terms, the one statement of
    # the terms): what the restated paper kernel buys.
    general = BatchPlant(batch, paper_kernel=False)
    start = time.perf_counter()
    for _ in range(max(steps // 5, 2)):
        general.integrate_period(xb, ub, dt, 1)
    rate_general = n * max(steps // 5, 2) / (time.perf_counter() - start)
    rows.append(Row(NAME, f'batch RK4, {n} gimbals (paper model, general kernel)',
                    rate_general / 1e6, 'M gimbal-steps/s', 'paper kernel, same run',
                    rate / 1e6, note='eom.terms alone; the paper kernel restates them'))
    # The exact model differs only when c2 != c3 (body C not axisymmetric about c1).
    exact = BatchPlant(GimbalBatch.broadcast(p, n, k2=np.linspace(0.5, 10.0, n), I2C=0.35),
                       'exact')
    start = time.perf_counter()
    for _ in range(max(steps // 5, 2)):
        exact.integrate_period(xb, ub, dt, 1)
    rate_exact = n * max(steps // 5, 2) / (time.perf_counter() - start)
    rows.append(Row(NAME, f'batch RK4, {n} gimbals (exact model)', rate_exact / 1e6,
                    'M gimbal-steps/s', note='general formula, sin/cos of q2 and q3 per stage'))
    # Accuracy of the batch: gimbal k2 = its own fig-2 k2 against the scalar plant.
    one = GimbalBatch.broadcast(p, 4)
    xs = np.repeat(x0[:, None], 4, axis=1)
    xf = x0.copy()
    bp = BatchPlant(one)
    for _ in range(1000):
        xs = bp.integrate_period(xs, np.repeat(u[:, None], 4, axis=1), dt, substeps)
        xf = fast.integrate_period(xf, u, dt, substeps)
    rows.append(Row(NAME, 'batch vs FastPlant after 1 s of fig 2', float(np.abs(xs[:, 0] - xf)
                    .max()), 'rad or rad/s', note='same equations; rounding only'))
    return rows
