"""Stability monitor: time to recompute the eigenvalues and the margins after a gain change."""

from __future__ import annotations

import time

from common import Row

NAME = 'monitor'


def run(quick: bool = False) -> list[Row]:
    from irst_ros.config import config_dir, defaults_file, parameters_for
    from irst_ros.core.control import Gains
    from irst_ros.core.linearize import OperatingPoint, closed_loop
    from irst_ros.core.params import GimbalParams
    from irst_ros.core.plant_config import period_ns
    from irst_ros.core.stability import analyse, gate

    values = parameters_for([defaults_file(), config_dir() / 'scenarios' / 'scan.yaml'],
                            '/irst/plant')
    p = GimbalParams.from_mapping({k: v for k, v in values.items() if k.startswith('gimbal.')})
    period = period_ns(float(values['rate_hz'])) * 1e-9

    def law(axis: str) -> Gains:
        v = parameters_for([defaults_file(), config_dir() / 'scenarios' / 'scan.yaml'],
                           f'/irst/{axis}_controller')
        return Gains(v['law'], v['k_v'], v['kp'], v['ki'], v['kd'], v['setpoint'],
                     v['rate_setpoint'], v['feedforward'])
    laws = [law(a) for a in ('azimuth', 'pitch', 'roll')]
    op = OperatingPoint(theta=0.005, phi=-0.003, omega=6.283)
    n = 200 if quick else 2000
    kps = [20.0 + 0.001 * i for i in range(n)]  # a new pitch gain each time

    def timed(fn) -> float:  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        for kp in kps:
            fn(kp)
        return (time.perf_counter() - start) / n

    def with_kp(kp: float) -> list[Gains]:
        g = laws[1]
        return [laws[0], Gains(g.law, g.k_v, kp, g.ki, g.kd, g.setpoint, g.rate_setpoint,
                               g.feedforward), laws[2]]
    t_analyse = timed(lambda kp: analyse(p, op, with_kp(kp), period))
    t_gate = timed(lambda kp: gate(p, op, with_kp(kp), period))
    t_eig = timed(lambda kp: closed_loop(p, op, with_kp(kp)))
    from irst_ros.core.loops import broken_loop
    from irst_ros.core.margins import axis_margins, loop_margins
    t_margins = timed(lambda kp: axis_margins(p, op, with_kp(kp), period=period))
    t_one = timed(lambda kp: loop_margins(broken_loop(p, op, with_kp(kp), 'pitch',
                                                      period=period)))
    # A quarter of the grid: what the figure owes to the points, not to the calls.
    import irst_ros.core.margins as margins_module
    points = margins_module.GRID_POINTS
    margins_module.GRID_POINTS = points // 4
    margins_module._grid.cache_clear()
    margins_module._grid_points.cache_clear()
    try:
        t_coarse = timed(lambda kp: axis_margins(p, op, with_kp(kp), period=period))
    finally:
        margins_module.GRID_POINTS = points
        margins_module._grid.cache_clear()
        margins_module._grid_points.cache_clear()

    # Where the six loops' time goes: the two closed loops built and decomposed (the
    # sensitivities' modal form), and the grid pass alone on their result.
    from irst_ros.core.loops import _open_at, linear_plant
    views = ((None, 0), (period, 0))
    plant = linear_plant(p, op)

    def decomposed(kp: float) -> list:  # type: ignore[type-arg]
        g = with_kp(kp)
        return margins_module._input_sensitivity(
            [_open_at(p, op, g, range(3), 'paper', per, delay, True, plant)
             for per, delay in views])
    t_decomposed = timed(decomposed)
    solved = margins_module._Loops([kind for kind, _ in decomposed(kps[0])], inverse=True)
    grids = [margins_module._grid(per) for per, _ in views]
    t_grid = timed(lambda kp: solved.grid(grids))

    # What a gain change costs in calls (the cost is per call, not per point): calls into
    # functions written in C (numpy's, besides the array operators) and Python calls.
    import sys
    calls = {'c_call': 0, 'call': 0}

    def count(frame, event, arg):  # type: ignore[no-untyped-def]
        if event in calls:
            calls[event] += 1
    sys.setprofile(count)
    try:
        axis_margins(p, op, with_kp(kps[0] + 0.5), period=period)
    finally:
        sys.setprofile(None)

    def one_by_one(kp: float) -> None:  # the path axis_margins replaced: six loop builds
        g = with_kp(kp)
        for axis in ('azimuth', 'pitch', 'roll'):
            for per in (None, period):
                loop_margins(broken_loop(p, op, g, axis, period=per))
    t_one_by_one = timed(one_by_one)
    import warnings

    import control
    loop = broken_loop(p, op, laws, 'pitch')
    system = control.ss(loop.A, loop.B, loop.C, loop.D)
    start = time.perf_counter()
    reps = 5 if quick else 20
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        for _ in range(reps):
            control.stability_margins(system)
    t_control = (time.perf_counter() - start) / reps
    well_under = 0.5 * period
    return [
        Row(NAME, 'margins of the six loops after a gain change (each axis continuous and '
            'sampled: GM, PM, delay margin, bandwidth, Ms, Mt, disk margin)', 1e6 * t_margins,
            'us', 'control period', 1e6 * period, '< half a period', t_margins < well_under),
        Row(NAME, 'the same six loops built and decomposed one by one (before: six loop '
            'builds and eigendecompositions instead of two closed loops)', 1e6 * t_one_by_one,
            'us', 'six loops from two closed loops', 1e6 * t_margins),
        Row(NAME, f'the six loops on a grid of {points // 4} points instead of {points}',
            1e6 * t_coarse, 'us', f'on {points} points, same run', 1e6 * t_margins,
            note='not a design: what the cost owes to the points (a coarser grid takes '
                 'more refinement steps)'),
        Row(NAME, 'of which: the two closed loops built and decomposed (modal form of the '
            'six sensitivities)', 1e6 * t_decomposed, 'us', 'the six loops', 1e6 * t_margins),
        Row(NAME, f'of which: the six sensitivities on the {points}-point grids',
            1e6 * t_grid, 'us', 'the six loops', 1e6 * t_margins,
            note='the rest: locating and refining the crossings and peaks, and the figures'),
        Row(NAME, "calls per gain change into functions written in C (numpy's; the array "
            'operators not counted)', calls['c_call'], 'calls',
            note=f"and {calls['call']} Python calls (sys.setprofile, one gain change)"),
        Row(NAME, 'margins of one sampled loop (pitch)', 1e6 * t_one, 'us'),
        Row(NAME, 'python-control 0.10.2 stability_margins, one continuous loop (GM, PM '
            'only), for comparison', 1e6 * t_control, 'us'),
        Row(NAME, 'full report after a gain change (analyse: eigenvalues, Lyapunov, '
            'sampled-data, cases)', 1e6 * t_analyse, 'us', 'control period', 1e6 * period,
            '< half a period', t_analyse < well_under),
        Row(NAME, "controller's stability gate on a gain change", 1e6 * t_gate, 'us',
            'control period', 1e6 * period, '< half a period', t_gate < well_under),
        Row(NAME, 'closed-loop state matrix alone (12 states with the integrators)',
            1e6 * t_eig, 'us'),
    ]
