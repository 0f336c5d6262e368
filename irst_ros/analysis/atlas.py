"""Stability atlas: predicted and simulated growth over a sweep of two quantities.

The sweep is the pitch velocity-feedback gain ``k_v`` (eq 30, N m s/rad) against the
azimuth scan rate Omega (rad/s). The azimuth holds Omega with the stack's rate loop
(``rate_pi`` without integral: viscous feed-forward c1 Omega plus kp (Omega - q1')),
roll has its own k_v. For every cell the predicted growth rate is the largest real
part of the analytic closed loop linearized at (0, 0, Omega), and the simulated one
is fitted to the log amplitude of pitch and roll in a nonlinear simulation of that
cell (the batch integrator, the laws sampled and held each control period).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from irst_ros.core.batch import GimbalBatch, LawBatch, closed_loop_run, growth_rate
from irst_ros.core.control import Gains
from irst_ros.core.linearize import OperatingPoint, closed_loop
from irst_ros.core.params import GimbalParams
from irst_ros.core.stability import eigen_modes

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Atlas:
    """Growth rates (1/s) on a grid; arrays of shape (len(omega), len(k_v))."""

    k_v: Array          # pitch gains (N m s/rad), shape (nx,)
    omega: Array        # azimuth rates (rad/s), shape (ny,)
    predicted: Array
    simulated: Array
    k_v_roll: float
    azimuth_kp: float
    params: GimbalParams

    @property
    def agreement(self) -> float:
        """Largest |simulated - predicted| (1/s) over the grid."""
        return float(np.abs(self.simulated - self.predicted).max())


def _laws(p: GimbalParams, omega: float, k_v: float, k_v_roll: float,
          azimuth_kp: float) -> list[Gains]:
    return [Gains.rate_pi(kp=azimuth_kp, rate_setpoint=omega),
            Gains.velocity_feedback(k_v=k_v), Gains.velocity_feedback(k_v=k_v_roll)]


def predicted_rates(p: GimbalParams, k_v: Array, omega: Array, k_v_roll: float,
                    azimuth_kp: float, model: str = 'paper') -> Array:
    """Largest real part (1/s) of the closed loop's eigenvalues per (omega, k_v) cell."""
    out = np.empty((len(omega), len(k_v)))
    for i, w in enumerate(omega):
        op = OperatingPoint(omega=float(w))
        for j, k in enumerate(k_v):
            lam, _ = eigen_modes(closed_loop(
                p, op, _laws(p, float(w), float(k), k_v_roll, azimuth_kp), model))
            out[i, j] = float(lam.real.max())
    return out


def simulated_rates(p: GimbalParams, k_v: Array, omega: Array, k_v_roll: float,
                    azimuth_kp: float, *, duration: float, rate_hz: float, substeps: int = 1,
                    model: str = 'paper', amplitude: float = 1e-3) -> Array:
    """Growth rate (1/s) of pitch and roll fitted over the second half of a nonlinear
    run of ``duration`` s per cell, from q2 = q3 = ``amplitude`` rad and q1' = Omega."""
    kk, ww = np.meshgrid(k_v, omega)
    n = kk.size
    cells = [_laws(p, float(w), float(k), k_v_roll, azimuth_kp)
             for k, w in zip(kk.ravel(), ww.ravel())]
    laws = [LawBatch.of([cell[axis] for cell in cells]) for axis in range(3)]
    x0 = np.zeros((6, n))
    x0[1] = x0[2] = amplitude
    x0[3] = ww.ravel()
    dt = 1.0 / rate_hz
    steps = int(round(duration * rate_hz))
    every = max(1, steps // 2000)
    kept_t: list[float] = []
    kept: list[Array] = []

    class Keep:
        """Keeps every ``every``-th state of the second half."""

        def add_state(self, k: int, x: Array) -> None:
            if k and k % every == 0 and k >= steps // 2:
                kept_t.append(k * dt)
                kept.append(x[[1, 2, 4, 5]].copy())

        def add_torque(self, motor: Array, limits: Array) -> None:
            pass
    # The stack's laws (irst_ros.core.control.law_output), sampled and held.
    closed_loop_run(GimbalBatch.broadcast(p, n), laws, x0, dt=dt, steps=steps,
                    substeps=substeps, model=model, torque_limit=np.full(n, np.inf),
                    observer=Keep(), elementwise=False)
    t, h = np.array(kept_t), np.stack(kept)
    # Natural frequencies weigh angle against rate, so the amplitude hardly ripples.
    w2 = math.sqrt(max(p.k2, 1e-6) / (p.I2B + p.I2C))
    w3 = math.sqrt(max(p.k3, 1e-6) / p.I1C)
    amplitude2 = h[:, 0] ** 2 + (h[:, 2] / w2) ** 2 + h[:, 1] ** 2 + (h[:, 3] / w3) ** 2
    return growth_rate(t, np.sqrt(amplitude2)).reshape(kk.shape)


def stability_atlas(p: GimbalParams, k_v: Array, omega: Array, *, k_v_roll: float = 0.0,
                    azimuth_kp: float = 10.0, duration: float = 10.0,
                    rate_hz: float = 1000.0, substeps: int = 1,
                    model: str = 'paper', client: Any = None) -> Atlas:
    """Predicted and simulated growth over the (k_v pitch, Omega) grid.

    Parameters
    ----------
    k_v : pitch gains (N m s/rad), shape (nx,); omega : azimuth rates (rad/s), (ny,).
    k_v_roll : roll gain (N m s/rad). azimuth_kp : azimuth rate-loop gain (N m s/rad).
    duration : simulated seconds per cell; rate_hz : control rate (Hz).
    client : a Dask client (:func:`irst_ros.analysis.distribute.client_for`): the rows of
        the grid are simulated on its cluster, a task per row, and agree with the
        in-process atlas to rounding; None: all cells at once, here.
    """
    from irst_ros.analysis.distribute import run_tasks
    k_v, omega = np.asarray(k_v, dtype=float), np.asarray(omega, dtype=float)
    rows = [omega] if client is None else [omega[i:i + 1] for i in range(omega.size)]
    simulated = np.empty((omega.size, k_v.size))

    def keep(i: int, rates: Array) -> None:
        at = 0 if client is None else i
        simulated[at:at + rates.shape[0]] = rates
    run_tasks(_simulated_rows, [(p, k_v, row, k_v_roll, azimuth_kp, duration, rate_hz,
                                 substeps, model) for row in rows],
              client=client, on_result=keep)
    return Atlas(k_v, omega, predicted_rates(p, k_v, omega, k_v_roll, azimuth_kp, model),
                 simulated, k_v_roll, azimuth_kp, p)


def _simulated_rows(p: GimbalParams, k_v: Array, omega: Array, k_v_roll: float,
                    azimuth_kp: float, duration: float, rate_hz: float, substeps: int,
                    model: str) -> Array:
    return simulated_rates(p, k_v, omega, k_v_roll, azimuth_kp, duration=duration,
                           rate_hz=rate_hz, substeps=substeps, model=model)


def plot_atlas(atlas: Atlas, path: Path) -> Path:
    """Write the two heat maps side by side with the case boundaries; return ``path``."""
    from irst_ros.analysis.figures import save, use_agg
    plt = use_agg()
    from matplotlib.colors import TwoSlopeNorm

    p = atlas.params
    both = np.concatenate([atlas.predicted.ravel(), atlas.simulated.ravel()])
    span = max(float(np.abs(both).max()), 1e-9)
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-span, vmax=span)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True, constrained_layout=True)
    dk, dw = np.diff(atlas.k_v).mean() / 2, np.diff(atlas.omega).mean() / 2
    extent = (atlas.k_v[0] - dk, atlas.k_v[-1] + dk, atlas.omega[0] - dw, atlas.omega[-1] + dw)
    for ax, data, title in ((axes[0], atlas.predicted, 'predicted (linearized closed loop)'),
                            (axes[1], atlas.simulated, 'simulated (nonlinear, fitted)')):
        image = ax.imshow(data, origin='lower', aspect='auto', extent=extent, cmap='RdBu_r',
                          norm=norm, interpolation='nearest')
        if data.min() < 0.0 < data.max():
            ax.contour(atlas.k_v, atlas.omega, data, levels=[0.0], colors='k',
                       linewidths=1.5)
        # Paper cases for pitch: I on k_v = c2, II left of it (damped), III right.
        ax.axvline(p.c2, color='k', linestyle='--', linewidth=1)
        ax.text(p.c2, atlas.omega[-1], ' case I (k = c2)', va='top', fontsize=8)
        ax.text(atlas.k_v[0], atlas.omega[-1], ' II', va='top', ha='left', fontsize=10)
        ax.text(atlas.k_v[-1], atlas.omega[-1], 'III ', va='top', ha='right', fontsize=10)
        if p.inertia_difference > 0:  # pitch loses its stiffness at k2 = D Omega^2
            w = math.sqrt(p.k2 / p.inertia_difference)
            if atlas.omega[0] <= w <= atlas.omega[-1]:
                ax.axhline(w, color='k', linestyle=':', linewidth=1)
                ax.text(atlas.k_v[0], w, ' k2 = D Omega^2', va='bottom', fontsize=8)
        ax.set_title(title)
        ax.set_xlabel('pitch k_v (N m s/rad)')
    axes[0].set_ylabel('azimuth rate Omega (rad/s)')
    fig.colorbar(image, ax=axes, label='growth rate of pitch/roll (1/s)')
    return save(fig, path, title=f'Stability atlas: roll k_v = {atlas.k_v_roll:g}, azimuth '
                f'rate loop kp = {atlas.azimuth_kp:g}; largest |simulated - predicted| '
                f'{atlas.agreement:.3g} 1/s', title_size=12, dpi=110)
