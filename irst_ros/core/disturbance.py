"""Disturbance torques as pure functions of simulation time.

An axis' disturbance is ``scale * sum(enabled components)``. Every component is a
function of the simulated time alone (no hidden state), so a lockstep run is the
same whatever the machine load, and a signal can be evaluated at any instant:

=========  =========================================================================
constant   ``value``
step       ``amplitude`` for ``t >= start``
sine       ``amplitude * sin(2 pi frequency_hz (t - start) + phase)`` for ``t >= start``
chirp      linear sweep ``frequency_hz`` -> ``frequency_end_hz`` over ``duration`` from
           ``start``, amplitude ``amplitude``, zero outside the sweep
log_chirp  logarithmic sweep ``frequency_hz`` -> ``frequency_end_hz`` over ``duration``
           from ``start`` (equal time per octave: the excitation a frequency-response
           measurement wants), amplitude ``amplitude``, zero outside the sweep
stepped    stepped sine: ``points`` log-spaced frequencies from ``frequency_hz`` to
           ``frequency_end_hz``, ``dwell`` s each from ``start``, each dwell starting at
           phase 0; zero after the last (:func:`stepped_frequencies` gives the steps)
noise      band-limited noise of standard deviation ``std`` up to ``bandwidth_hz``: a
           sum of ``NOISE_TONES`` sines with seeded random frequencies and phases
           (Gaussian by the central limit theorem; reproducible from ``seed``)
pulse      ``amplitude`` during the first ``width`` s of every ``period`` from ``start``;
           ``period = 0`` gives one pulse (an impulse of area amplitude * width)
=========  =========================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from irst_ros.core.state import AXES
from irst_ros.errors import ParameterError

NOISE_TONES = 64

COMPONENT_FIELDS: dict[str, dict[str, tuple[str, float, float]]] = {
    # component: {field: (unit, lo, hi)}
    'constant': {'value': ('N*m', -1e4, 1e4)},
    'step': {'amplitude': ('N*m', -1e4, 1e4), 'start': ('s', 0.0, 1e9)},
    'sine': {'amplitude': ('N*m', -1e4, 1e4), 'frequency_hz': ('Hz', 0.0, 1e4),
             'phase': ('rad', -1e3, 1e3), 'start': ('s', 0.0, 1e9)},
    'chirp': {'amplitude': ('N*m', -1e4, 1e4), 'frequency_hz': ('Hz', 0.0, 1e4),
              'frequency_end_hz': ('Hz', 0.0, 1e4), 'start': ('s', 0.0, 1e9),
              'duration': ('s', 1e-6, 1e9)},
    'log_chirp': {'amplitude': ('N*m', -1e4, 1e4), 'frequency_hz': ('Hz', 1e-4, 1e4),
                  'frequency_end_hz': ('Hz', 1e-4, 1e4), 'start': ('s', 0.0, 1e9),
                  'duration': ('s', 1e-6, 1e9)},
    'stepped': {'amplitude': ('N*m', -1e4, 1e4), 'frequency_hz': ('Hz', 1e-4, 1e4),
                'frequency_end_hz': ('Hz', 1e-4, 1e4), 'points': ('', 1, 10_000),
                'dwell': ('s', 1e-3, 1e6), 'start': ('s', 0.0, 1e9)},
    'noise': {'std': ('N*m', 0.0, 1e4), 'bandwidth_hz': ('Hz', 1e-3, 1e4),
              'seed': ('', 0, 2**31 - 1)},
    'pulse': {'amplitude': ('N*m', -1e4, 1e4), 'period': ('s', 0.0, 1e9),
              'width': ('s', 0.0, 1e9), 'start': ('s', 0.0, 1e9)},
}
"""Every component's fields with unit and admissible range; ROS descriptors come from here."""

INTEGER_FIELDS = ('seed', 'points')
"""Fields that are whole numbers (integer ROS parameters)."""

SWEEPS = ('chirp', 'log_chirp', 'stepped')
"""Components that sweep a frequency band (a frequency-response measurement's input)."""


@dataclass(frozen=True)
class Component:
    """One enabled term of an axis' disturbance: its kind and its field values."""

    kind: str
    values: Mapping[str, float]


@dataclass(frozen=True)
class AxisDisturbance:
    """The disturbance of one axis: a scale and its enabled components."""

    scale: float
    components: tuple[Component, ...]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], prefix: str) -> AxisDisturbance:
        """Build from flat parameters ``<prefix>.scale``, ``<prefix>.<kind>.enabled``, ...

        Raises
        ------
        ParameterError
            Naming the parameter that is missing, not finite or out of range.
        """
        def get(name: str) -> Any:
            key = f'{prefix}.{name}'
            if key not in values:
                raise ParameterError(f'missing disturbance parameter {key!r}')
            return values[key]

        scale = _number(f'{prefix}.scale', get('scale'), -1e4, 1e4)
        components = []
        for kind, spec in COMPONENT_FIELDS.items():
            if not get(f'{kind}.enabled'):
                continue
            comp = {name: _number(f'{prefix}.{kind}.{name}', get(f'{kind}.{name}'), lo, hi)
                    for name, (_, lo, hi) in spec.items()}
            if kind in ('log_chirp', 'stepped') and \
                    comp['frequency_end_hz'] < comp['frequency_hz']:
                raise ParameterError(
                    f'{prefix}.{kind}: frequency_end_hz ({comp["frequency_end_hz"]:g} Hz) is '
                    f'below frequency_hz ({comp["frequency_hz"]:g} Hz); a sweep goes upwards')
            if kind == 'stepped' and comp['points'] != int(comp['points']):
                raise ParameterError(f'{prefix}.stepped.points must be a whole number, got '
                                     f'{comp["points"]:g}')
            if kind == 'pulse' and comp['period'] > 0 and comp['width'] > comp['period']:
                raise ParameterError(f'{prefix}.pulse.width ({comp["width"]} s) exceeds its '
                                     f'period ({comp["period"]} s)')
            components.append(Component(kind, comp))
        return cls(scale, tuple(components))

    def check_rate(self, rate_hz: float, prefix: str) -> None:
        """Refuse a tone or sweep at or above the Nyquist frequency of ``rate_hz`` (Hz):
        sampled at the control rate it would alias to a lower frequency.

        Raises
        ------
        ParameterError
            Naming the component and field, the limit, and the fix.
        """
        nyquist = 0.5 * rate_hz
        for comp in self.components:
            for name in ('frequency_hz', 'frequency_end_hz'):
                f = comp.values.get(name)
                if f is not None and f >= nyquist:
                    raise ParameterError(
                        f'{prefix}.{comp.kind}.{name} = {f:g} Hz is at or above the Nyquist '
                        f'frequency {nyquist:g} Hz of rate_hz {rate_hz:g}: it would alias; '
                        f'keep the band below {nyquist:g} Hz or raise rate_hz')

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        """Return the disturbance torque (N m) at simulated time(s) ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        total = np.zeros_like(t)
        for comp in self.components:
            total = total + _SIGNALS[comp.kind](t, comp.values)
        return self.scale * total


class Lookahead:
    """Every axis' disturbance evaluated ahead on the states' stamp grid.

    The plant stamps state k with ``t0 + k * period`` (ns), so one vectorized call per
    axis serves ``block`` states, where evaluating each state alone costs numpy's
    per-call overhead every time. A stamp off the grid (a restart, another period)
    starts a new block from it. Times are formed as the direct call forms them,
    ``stamp_ns * 1e-9``, and the values equal direct evaluation.

    Parameters
    ----------
    axes : the disturbances of azimuth, pitch, roll
    period_ns : int, the nominal control period (ns)
    block : int, states evaluated per call
    """

    def __init__(self, axes: Sequence[AxisDisturbance], period_ns: int,
                 block: int = 1000) -> None:
        self.axes = tuple(axes)
        self.period_ns = int(period_ns)
        self.block = int(block)
        self._first = 0
        self._values: list[list[float]] = []

    def __call__(self, stamp_ns: int) -> list[float]:
        """Return each axis' torque (N m) at ``stamp_ns`` (simulated ns), shape (3,)."""
        k, off_grid = divmod(stamp_ns - self._first, self.period_ns)
        if off_grid or not 0 <= k < len(self._values):
            self._first, k = stamp_ns, 0
            stamps = stamp_ns + self.period_ns * np.arange(self.block, dtype=np.int64)
            t = stamps.astype(float) * 1e-9
            self._values = np.stack([axis(t) for axis in self.axes], axis=1).tolist()
        return self._values[k]


def _number(name: str, value: Any, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{name} must be a number, got {value!r}')
    if not math.isfinite(value) or not lo <= value <= hi:
        raise ParameterError(f'{name} = {value} is outside [{lo:g}, {hi:g}]')
    return float(value)


def _constant(t: NDArray[np.float64], v: Mapping[str, float]) -> NDArray[np.float64]:
    return np.full_like(t, v['value'])


def _step(t: NDArray[np.float64], v: Mapping[str, float]) -> NDArray[np.float64]:
    return np.where(t >= v['start'], v['amplitude'], 0.0)


def _sine(t: NDArray[np.float64], v: Mapping[str, float]) -> NDArray[np.float64]:
    s = t - v['start']
    return np.where(s >= 0.0, v['amplitude'] * np.sin(
        2.0 * np.pi * v['frequency_hz'] * s + v['phase']), 0.0)


def _chirp(t: NDArray[np.float64], v: Mapping[str, float]) -> NDArray[np.float64]:
    s = t - v['start']
    rate = (v['frequency_end_hz'] - v['frequency_hz']) / v['duration']
    phase = 2.0 * np.pi * (v['frequency_hz'] * s + 0.5 * rate * s * s)
    inside = (s >= 0.0) & (s <= v['duration'])
    return np.where(inside, v['amplitude'] * np.sin(phase), 0.0)


def _log_chirp(t: NDArray[np.float64], v: Mapping[str, float]) -> NDArray[np.float64]:
    s = t - v['start']
    f0, f1, span = v['frequency_hz'], v['frequency_end_hz'], v['duration']
    if f1 == f0:
        phase = 2.0 * np.pi * f0 * s
    else:  # f(s) = f0 (f1/f0)^(s/T); phase = 2 pi f0 T (k^(s/T) - 1) / ln k
        k = math.log(f1 / f0)
        phase = 2.0 * np.pi * f0 * span / k * np.expm1(k * np.clip(s, 0.0, span) / span)
    inside = (s >= 0.0) & (s <= span)
    return np.where(inside, v['amplitude'] * np.sin(phase), 0.0)


def stepped_frequencies(values: Mapping[str, float]) -> NDArray[np.float64]:
    """The frequencies (Hz) of a ``stepped`` component, shape (points,), log-spaced."""
    n = int(values['points'])
    return np.geomspace(values['frequency_hz'], values['frequency_end_hz'], n)


def _stepped(t: NDArray[np.float64], v: Mapping[str, float]) -> NDArray[np.float64]:
    s = t - v['start']
    freqs = stepped_frequencies(v)
    k = np.floor(s / v['dwell']).astype(np.int64)
    inside = (s >= 0.0) & (k < freqs.size)
    f = freqs[np.clip(k, 0, freqs.size - 1)]
    local = s - k * v['dwell']
    return np.where(inside, v['amplitude'] * np.sin(2.0 * np.pi * f * local), 0.0)


@lru_cache(maxsize=64)
def noise_tones(seed: int, bandwidth_hz: float) -> tuple[NDArray[np.float64],
                                                          NDArray[np.float64]]:
    """Return the seeded tone frequencies (Hz) and phases (rad) of the noise, shape (64,)."""
    rng = np.random.default_rng(int(seed))
    return rng.uniform(0.0, bandwidth_hz, NOISE_TONES), rng.uniform(0, 2 * np.pi, NOISE_TONES)


def _noise(t: NDArray[np.float64], v: Mapping[str, float]) -> NDArray[np.float64]:
    freqs, phases = noise_tones(int(v['seed']), v['bandwidth_hz'])
    amplitude = v['std'] * math.sqrt(2.0 / NOISE_TONES)
    arg = 2.0 * np.pi * np.multiply.outer(t, freqs) + phases
    return amplitude * np.sin(arg).sum(axis=-1)


def _pulse(t: NDArray[np.float64], v: Mapping[str, float]) -> NDArray[np.float64]:
    s = t - v['start']
    phase = np.mod(s, v['period']) if v['period'] > 0 else s
    return np.where((s >= 0.0) & (phase < v['width']), v['amplitude'], 0.0)


_SIGNALS = {'constant': _constant, 'step': _step, 'sine': _sine, 'chirp': _chirp,
            'log_chirp': _log_chirp, 'stepped': _stepped, 'noise': _noise, 'pulse': _pulse}
assert set(_SIGNALS) == set(COMPONENT_FIELDS)


def component_names() -> list[str]:
    """Return every flat parameter name below an axis prefix, e.g. ``sine.frequency_hz``."""
    names = ['scale']
    for kind, spec in COMPONENT_FIELDS.items():
        names.append(f'{kind}.enabled')
        names += [f'{kind}.{name}' for name in spec]
    return names


@dataclass(frozen=True)
class DisturbanceConfig:
    """All three axes' signals and the master switch."""

    enabled: bool
    axes: tuple[AxisDisturbance, AxisDisturbance, AxisDisturbance]

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> DisturbanceConfig:
        axes = tuple(AxisDisturbance.from_mapping(values, a) for a in AXES)
        for axis, signal in zip(AXES, axes):
            signal.check_rate(float(values['rate_hz']), axis)
        return cls(bool(values['enabled']), axes)  # type: ignore[arg-type]
