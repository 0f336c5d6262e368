"""The sensors a servo loop closes on: a rate gyro and an encoder per axis.

The plant's state is exact; a real loop sees it through sensors. Per axis, once per
control period ``T``:

- **Rate gyro.** The true rate through a first-order lag of bandwidth ``f_c``
  (``y[k] = a y[k-1] + (1 - a) rate[k]``, ``a = exp(-2 pi f_c T)``; none at 0 Hz),
  plus a bias that walks, ``b[k+1] = b[k] + K sqrt(T) n[k]`` (rate random walk ``K``,
  rad/s/sqrt(s), from ``bias`` at the start), plus white noise of one-sided power
  spectral density ``noise_density^2`` ((rad/s)^2/Hz; a sample's standard deviation
  is ``noise_density sqrt(1 / (2 T))``; the IEEE angle random walk coefficient is
  ``noise_density / sqrt(2)``), delivered ``delay_periods`` whole periods late.
- **Encoder.** The angle in whole counts: ``floor(q / step) step`` with
  ``step = 2 pi / counts_per_rev``; exact with 0 counts.

Noise comes from one seeded generator per axis (numpy PCG64), drawn in a fixed order
each period, so a lockstep run repeats exactly and a reset starts the same sequence.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from irst_ros.core.params import ParameterError, axis_vector, real
from irst_ros.core.state import AXES, VELOCITY

MEASURED_TOPIC = 'measured/joint_states'
"""The plant's topic of what the sensors read (sensor_msgs/JointState: position from the
encoders, velocity from the gyros), relative to its namespace; only with sensors on."""

MAX_DELAY_PERIODS = 1000
"""Longest gyro delay, in control periods."""


@dataclass(frozen=True)
class Sensors:
    """Gyro and encoder of each axis (azimuth, pitch, roll); tuples of three floats.

    Attributes
    ----------
    enabled : bool
        False: the loop closes on the true state (the paper's perfect feedback).
    noise_density : (3,) rad/s/sqrt(Hz)
        White rate noise, as the square root of its one-sided PSD.
    bias : (3,) rad/s
        Gyro bias at the start (and after a reset).
    bias_walk : (3,) rad/s/sqrt(s)
        Rate random walk of the bias.
    bandwidth_hz : (3,) Hz
        First-order bandwidth of the gyro; 0 is no lag.
    delay_periods : int
        Whole control periods between a rate and its gyro reading.
    counts_per_rev : (3,) counts
        Encoder resolution; 0 reads the exact angle.
    seed : int
        Seed of the noise (axis i draws from seed + i).
    """

    enabled: bool = False
    noise_density: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias_walk: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bandwidth_hz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    delay_periods: int = 0
    counts_per_rev: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ('noise_density', 'bias', 'bias_walk', 'bandwidth_hz', 'counts_per_rev'):
            object.__setattr__(self, name, axis_vector(f'sensors.{name}', getattr(self, name)))
        for name in ('noise_density', 'bias_walk', 'bandwidth_hz', 'counts_per_rev'):
            for axis, v in zip(AXES, getattr(self, name)):
                if v < 0.0:
                    raise ParameterError(f'sensors.{name} of {axis} must be >= 0, got {v}')
        for axis, counts in zip(AXES, self.counts_per_rev):
            if counts != int(counts):
                raise ParameterError(f'sensors.counts_per_rev of {axis} must be a whole '
                                     f'number of counts, got {counts}')
        delay = self.delay_periods
        if isinstance(delay, bool) or not float(delay).is_integer() or not \
                0 <= delay <= MAX_DELAY_PERIODS:
            raise ParameterError(f'sensors.delay_periods must be a whole number in '
                                 f'[0, {MAX_DELAY_PERIODS}], got {delay}')
        object.__setattr__(self, 'delay_periods', int(delay))
        if isinstance(self.seed, bool) or not float(self.seed).is_integer() or self.seed < 0:
            raise ParameterError(f'sensors.seed must be a whole number >= 0, got {self.seed}')
        object.__setattr__(self, 'seed', int(self.seed))

    def check_rate(self, rate_hz: float) -> None:
        """Refuse a gyro bandwidth at or above the Nyquist frequency of the control rate
        (Hz): a discrete lag there is no longer the lag asked for."""
        for axis, f_c in zip(AXES, self.bandwidth_hz):
            if f_c > 0.0 and f_c >= 0.5 * rate_hz:
                raise ParameterError(
                    f'sensors.bandwidth_hz of {axis} ({f_c:g} Hz) is at or above the Nyquist '
                    f'frequency of the {rate_hz:g} Hz control rate ({0.5 * rate_hz:g} Hz); '
                    f'use 0 for no lag, or a lower bandwidth')

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> Sensors:
        """From the plant's ``sensors.*`` parameters; raise ParameterError."""
        enabled = values['sensors.enabled']
        if not isinstance(enabled, bool):
            raise ParameterError(f'sensors.enabled must be true or false, got {enabled!r}')
        for name in ('sensors.delay_periods', 'sensors.seed'):
            real(name, values[name])
        return cls(enabled=enabled,
                   **{name: values[f'sensors.{name}'] for name in (
                       'noise_density', 'bias', 'bias_walk', 'bandwidth_hz', 'delay_periods',
                       'counts_per_rev', 'seed')})


class SensorModel:
    """What the sensors read, period by period; :meth:`reset` starts the noise again."""

    def __init__(self, sensors: Sensors, period: float) -> None:
        if not period > 0.0:
            raise ParameterError(f'the sensors need a positive control period, got {period} s')
        self.sensors, self.period = sensors, period
        self._lag = [math.exp(-2.0 * math.pi * f * period) if f > 0.0 else 0.0
                     for f in sensors.bandwidth_hz]
        self._sigma = [d * math.sqrt(0.5 / period) for d in sensors.noise_density]
        self._walk = [k * math.sqrt(period) for k in sensors.bias_walk]
        self._step = [2.0 * math.pi / c if c > 0 else 0.0 for c in sensors.counts_per_rev]
        self.reset()

    def reset(self) -> None:
        """Back to the start: biases, filters, delay line and noise sequences."""
        s = self.sensors
        self._rng = [np.random.Generator(np.random.PCG64(s.seed + i)) for i in range(3)]
        self.bias = list(s.bias)
        self._filtered: list[float] | None = None
        self._line: deque[list[float]] = deque(maxlen=s.delay_periods + 1)

    def read(self, x: Sequence[float]) -> tuple[list[float], list[float]]:
        """The encoder angles (rad) and gyro rates (rad/s) for true state ``x`` (6,);
        call once per control period, in order."""
        rates = [float(v) for v in x[VELOCITY]]
        if self._filtered is None:
            self._filtered = rates   # a gyro switched on at rest-or-rate reads that rate
        else:
            self._filtered = [a * y + (1.0 - a) * r
                              for a, y, r in zip(self._lag, self._filtered, rates)]
        gyro = []
        for i in range(3):
            white, walk = self._rng[i].standard_normal(2)
            gyro.append(self._filtered[i] + self.bias[i] + self._sigma[i] * float(white))
            self.bias[i] += self._walk[i] * float(walk)
        self._line.append(gyro)
        delayed = self._line[0]
        angles = [float(q) if step == 0.0 else math.floor(float(q) / step) * step
                  for q, step in zip(x[0:3], self._step)]
        return angles, list(delayed)


__all__ = ['MEASURED_TOPIC', 'SensorModel', 'Sensors']
