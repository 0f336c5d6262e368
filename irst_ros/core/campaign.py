"""Monte Carlo campaigns: how parameters spread, each sample's draw, the loop's figures.

A campaign varies some of a scenario's parameters, each by a :class:`Spread` (normal,
uniform or log-uniform, optionally truncated to bounds, optionally relative to the
scenario's value), and runs every sample on the batch integrator. Sample ``i`` is drawn
from its own generator, seeded by the campaign seed and ``i``
(``numpy.random.SeedSequence(seed, spawn_key=(i,))``), so what a sample is does not
depend on how the samples are chunked or which worker draws them.

:class:`LoopMetrics` accumulates a run's figures step by step, for a batch of samples
(arrays of shape (n,)) or for one recorded run (n = 1), with one definition of each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr, ndtri

from irst_ros.core.control import TUNABLE
from irst_ros.core.params import GimbalParams
from irst_ros.core.state import AXES, RATE
from irst_ros.errors import ParameterError

Array = NDArray[np.float64]

DISTRIBUTIONS = ('normal', 'uniform', 'loguniform')



VECTOR_SPREADS = ('friction.coulomb', 'friction.static', 'friction.stribeck_velocity',
                  'sensors.noise_density', 'sensors.bias', 'sensors.bias_walk')
"""Per-axis plant parameters a campaign may spread, as ``<name>.<axis>``
(``friction.coulomb.pitch``)."""


def spreadable() -> tuple[str, ...]:
    """Every parameter name a campaign may spread: as ``irst up --set`` spells it, and
    the per-axis entries of :data:`VECTOR_SPREADS`."""
    return (*(f'gimbal.{f.name}' for f in fields(GimbalParams)), 'torque_limit',
            *(f'{a}_controller.{g}' for a in AXES for g in TUNABLE),
            *(f'{v}.{a}' for v in VECTOR_SPREADS for a in AXES))


@dataclass(frozen=True)
class Spread:
    """How one parameter spreads over a campaign.

    Attributes
    ----------
    name : str
        The parameter, as ``irst up --set`` names it (``gimbal.I3A``,
        ``pitch_controller.kp``, ``torque_limit``); one of :func:`spreadable`.
    distribution : str
        ``normal`` (``mean``, ``std``), ``uniform`` or ``loguniform`` (``low``, ``high``).
    mean, std, low, high : float
        The distribution's parameters, in the parameter's unit, or as a factor of the
        scenario's value when ``relative``.
    bounds : (float, float)
        Truncation: draws fall inside (the normal is truncated, not clipped).
    relative : bool
        The drawn number multiplies the scenario's value (``mean: 1, std: 0.1`` is ±10 %).
    """

    name: str
    distribution: str
    mean: float = 0.0
    std: float = 0.0
    low: float = -math.inf
    high: float = math.inf
    bounds: tuple[float, float] = (-math.inf, math.inf)
    relative: bool = False

    @classmethod
    def from_mapping(cls, name: str, values: Mapping[str, Any]) -> Spread:
        """Build from a campaign file's entry, e.g. ``{distribution: normal, mean: 1.0,
        std: 0.1, relative: true, bounds: [0.5, 1.5]}``; raise ParameterError."""
        if name not in spreadable():
            raise ParameterError(
                f'parameter {name!r} cannot be spread; choose among {", ".join(spreadable())}')
        if not isinstance(values, Mapping):
            raise ParameterError(f'{name}: expected a mapping such as {{distribution: normal, '
                                 f'mean: 1.0, std: 0.1}}, got {values!r}')
        known = {'distribution', 'mean', 'std', 'low', 'high', 'bounds', 'relative'}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(f'{name}: unknown key(s) {", ".join(unknown)}; '
                                 f'known: {", ".join(sorted(known))}')
        kind = values.get('distribution')
        if kind not in DISTRIBUTIONS:
            raise ParameterError(f'{name}: distribution must be one of '
                                 f'{", ".join(DISTRIBUTIONS)}, got {kind!r}')
        need = ('mean', 'std') if kind == 'normal' else ('low', 'high')
        missing = [k for k in need if k not in values]
        if missing:
            raise ParameterError(f'{name}: a {kind} distribution needs {" and ".join(need)}')
        numbers = {k: _number(name, k, values[k]) for k in need}
        bounds = values.get('bounds', [-math.inf, math.inf])
        if not (isinstance(bounds, Sequence) and len(bounds) == 2):
            raise ParameterError(f'{name}: bounds must be [low, high], got {bounds!r}')
        lo, hi = (_number(name, 'bounds', b, finite=False) for b in bounds)
        relative = values.get('relative', False)
        if not isinstance(relative, bool):
            raise ParameterError(f'{name}: relative must be true or false, got {relative!r}')
        spread = cls(name, kind, bounds=(lo, hi), relative=relative, **numbers)
        spread._check()
        return spread

    def _check(self) -> None:
        lo, hi = self.bounds
        if not lo < hi:
            raise ParameterError(f'{self.name}: bounds must have low < high, got {self.bounds}')
        if self.distribution == 'normal':
            if not self.std > 0.0:
                raise ParameterError(f'{self.name}: std must be > 0, got {self.std}')
            if ndtr((hi - self.mean) / self.std) - ndtr((lo - self.mean) / self.std) < 1e-12:
                raise ParameterError(f'{self.name}: the bounds {self.bounds} hold none of '
                                     f'N({self.mean}, {self.std}); widen them')
            return
        if not self.low < self.high:
            raise ParameterError(f'{self.name}: needs low < high, got {self.low}, {self.high}')
        if self.distribution == 'loguniform' and not self.low > 0.0:
            raise ParameterError(f'{self.name}: a loguniform needs low > 0, got {self.low}')
        if max(self.low, lo) >= min(self.high, hi):
            raise ParameterError(f'{self.name}: the bounds {self.bounds} leave nothing of '
                                 f'[{self.low}, {self.high}]')

    def quantile(self, u: Array) -> Array:
        """The value at probability ``u`` (shape (n,), in [0, 1)) of the truncated
        distribution (a factor when ``relative``)."""
        lo, hi = self.bounds
        if self.distribution == 'normal':
            a, b = ndtr((lo - self.mean) / self.std), ndtr((hi - self.mean) / self.std)
            # Inside (0, 1) strictly: ndtri(0) is -inf.
            p = np.clip(a + u * (b - a), 1e-300, 1.0 - 1e-16)
            return np.clip(self.mean + self.std * ndtri(p), lo, hi)
        low, high = max(self.low, lo), min(self.high, hi)
        if self.distribution == 'uniform':
            return low + u * (high - low)
        return np.exp(math.log(low) + u * (math.log(high) - math.log(low)))


def _number(name: str, key: str, value: Any, *, finite: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            value = float(value)   # YAML reads 1e-3 as a string
        except (TypeError, ValueError):
            raise ParameterError(f'{name}: {key} must be a number, got {value!r}') from None
    value = float(value)
    if math.isnan(value) or (finite and not math.isfinite(value)):
        raise ParameterError(f'{name}: {key} must be a finite number, got {value}')
    return value


def draw(spreads: Sequence[Spread], seed: int, indices: Sequence[int] | Array) -> Array:
    """Each sample's uniform variates, shape (n, len(spreads)): sample ``i`` from its own
    generator, ``SeedSequence(seed, spawn_key=(i,))``, one variate per spread in order."""
    out = np.empty((len(indices), len(spreads)))
    for row, i in enumerate(indices):
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(i),)))
        out[row] = rng.random(len(spreads))
    return out


def sample_values(spreads: Sequence[Spread], nominal: Mapping[str, float], seed: int,
                  indices: Sequence[int] | Array) -> Array:
    """Each sample's parameter values, shape (n, len(spreads)), in the parameters' units:
    the quantiles of :func:`draw`, times ``nominal[name]`` where a spread is relative."""
    u = draw(spreads, seed, indices)
    values = np.empty_like(u)
    for j, spread in enumerate(spreads):
        values[:, j] = spread.quantile(u[:, j])
        if spread.relative:
            values[:, j] *= nominal[spread.name]
    return values


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054
                    ) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default); (0, 1) for no
    trials."""
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (
        1 + z * z / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


METRICS: dict[str, str] = {
    'los_rms_pitch': 'pitch LOS error RMS over the last three quarters (rad)',
    'los_rms_roll': 'roll LOS error RMS over the last three quarters (rad)',
    'los_peak_pitch': 'pitch LOS error peak over the last three quarters (rad)',
    'los_peak_roll': 'roll LOS error peak over the last three quarters (rad)',
    'rate_error_rms_azimuth': 'azimuth rate error RMS over the last three quarters (rad/s; '
                              'a rate_pi azimuth only)',
    'peak_torque_azimuth': 'largest azimuth motor torque (N m)',
    'peak_torque_pitch': 'largest pitch motor torque (N m)',
    'peak_torque_roll': 'largest roll motor torque (N m)',
    'saturation_share': 'share of axis-steps with a motor at its limit',
    'settling_time_azimuth': 'time of the last exit from the 2 % band of the azimuth step (s)',
    'settling_time_pitch': 'time of the last exit from the 2 % band of the pitch step (s)',
    'settling_time_roll': 'time of the last exit from the 2 % band of the roll step (s)',
}
"""Every figure a campaign computes per sample, with its definition (SI units). A
settling time is NaN for an axis that takes no step, and the run's duration for one
still outside its band at the end."""

SETTLING_BAND = 0.02


@dataclass
class LoopMetrics:
    """The figures of :data:`METRICS`, accumulated over a run of ``steps`` control periods.

    Parameters
    ----------
    steps : int
        Control periods in the run; the LOS window is the last three quarters of the
        ``steps + 1`` states, as the report's.
    dt : float
        Control period (s).
    setpoints : (float, float)
        Pitch and roll angles (rad) the LOS error is measured from, shape (n,) each or
        scalars.
    rate_setpoint : array, shape (n,), or None
        The azimuth rate setpoint (rad/s) of a ``rate_pi`` azimuth law.
    steps_to : dict
        ``{axis: (state index, target)}`` of each axis' step (targets shape (n,)).
    n : int
        Samples in the batch.
    """

    steps: int
    dt: float
    setpoints: tuple[Any, Any]
    rate_setpoint: Any
    steps_to: dict[str, tuple[int, Any]]
    n: int

    def __post_init__(self) -> None:
        n = self.n
        self.first = self.steps // 4       # states k >= first are in the LOS window
        self.count = self.steps + 1 - self.first
        self._sq = np.zeros((3, n))        # pitch, roll, azimuth rate: sum of squares
        self._peak = np.zeros((2, n))
        self._torque = np.zeros((3, n))
        self._at_limit = np.zeros(n)
        self._last_out = {axis: np.zeros(n) for axis in self.steps_to}
        self._start = {axis: None for axis in self.steps_to}
        self._limited_steps = 0

    def add_state(self, k: int, x: Array) -> None:
        """State ``k`` (0 .. steps), shape (6, n)."""
        t = k * self.dt
        if k >= self.first:
            for row, col in ((0, 1), (1, 2)):
                error = x[col] - self.setpoints[row]
                self._sq[row] += error * error
                np.maximum(self._peak[row], np.abs(error), out=self._peak[row])
            if self.rate_setpoint is not None:
                error = x[RATE['azimuth']] - self.rate_setpoint
                self._sq[2] += error * error
        for axis, (col, target) in self.steps_to.items():
            if self._start[axis] is None:
                self._start[axis] = np.array(x[col], dtype=float)
            band = SETTLING_BAND * np.abs(target - self._start[axis])
            outside = np.abs(x[col] - target) > band
            self._last_out[axis][outside] = t + self.dt   # inside from the next state on
            if k == self.steps:
                self._last_out[axis][outside] = t

    def add_torque(self, motor: Array, limits: Array) -> None:
        """One period's motor torques (3, n) (N m), and the limits (3, n) they met.

        A torque within 1e-12 of its limit (relative) is at it: a torque recovered from a
        record as applied minus disturbance is a few ulp off."""
        np.maximum(self._torque, np.abs(motor), out=self._torque)
        self._at_limit += (np.abs(motor) >= limits * (1.0 - 1e-12)).sum(axis=0)
        self._limited_steps += 1

    def result(self) -> dict[str, Array]:
        """Each figure of :data:`METRICS`, shape (n,)."""
        nan = np.full(self.n, np.nan)
        out = {'los_rms_pitch': np.sqrt(self._sq[0] / self.count),
               'los_rms_roll': np.sqrt(self._sq[1] / self.count),
               'los_peak_pitch': self._peak[0].copy(), 'los_peak_roll': self._peak[1].copy(),
               'rate_error_rms_azimuth': (np.sqrt(self._sq[2] / self.count)
                                          if self.rate_setpoint is not None else nan)}
        for j, axis in enumerate(AXES):
            out[f'peak_torque_{axis}'] = self._torque[j].copy()
            out[f'settling_time_{axis}'] = (self._last_out[axis].copy()
                                            if axis in self.steps_to else nan.copy())
        out['saturation_share'] = self._at_limit / max(1, 3 * self._limited_steps)
        return out
