"""The plant's validated configuration, built from its ROS parameters."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from irst_ros.core.base import BaseMotion
from irst_ros.core.faults import Fault, faults_from_values
from irst_ros.core.fast import FastPlant
from irst_ros.core.friction import Friction
from irst_ros.core.motor import Motor
from irst_ros.core.inputs import check_wait_for
from irst_ros.core.params import GimbalParams, axis_vector, check_model, real
from irst_ros.core.safety import SafetyConfig
from irst_ros.core.sensors import Sensors
from irst_ros.core.servo import ServoPlant
from irst_ros.core.state import axis_index
from irst_ros.errors import ParameterError

MODES = ('lockstep', 'realtime')


def check_mode(mode: str) -> str:
    """Return ``mode`` if it is a time mode, else raise ParameterError."""
    if mode not in MODES:
        raise ParameterError(f'mode must be one of {", ".join(MODES)}, got {mode!r}')
    return mode


def period_ns(rate_hz: float) -> int:
    """Return the control period in whole nanoseconds for ``rate_hz`` (Hz).

    Simulated time advances by exactly this many nanoseconds per step, so stamps
    and the integration step agree to the nanosecond.
    """
    if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= 1.0e5):
        raise ParameterError(f'rate_hz must be in (0, 100000] Hz, got {rate_hz}')
    return int(round(1.0e9 / rate_hz))


def _whole(value: Any) -> bool:
    return (not isinstance(value, bool) and isinstance(value, (int, float))
            and math.isfinite(value) and int(value) == value)


def _non_negative(name: str, value: Any) -> float:
    v = real(name, value)
    if not (math.isfinite(v) and v >= 0.0):
        raise ParameterError(f'{name} must be a finite number >= 0, got {value}')
    return v


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant needs to step, validated as a whole.

    Attributes are SI: inertias kg m^2, torques N m, angles rad, rates rad/s,
    times s (``stop_after``, ``warn_after``) except ``period_ns``.
    """

    gimbal: GimbalParams
    model: str
    mode: str
    rate_hz: float
    period_ns: int
    substeps: int
    torque_limit: float
    initial_position: tuple[float, float, float]
    initial_velocity: tuple[float, float, float]
    max_input_magnitude: float
    stop_after: float
    wait_for: tuple[str, ...]
    warn_after: float
    min_subscribers: int
    start_delay: float
    safety: SafetyConfig
    friction: Friction = Friction()
    sensors: Sensors = Sensors()
    min_law_subscribers: int = 0
    base: BaseMotion = BaseMotion()
    motor: Motor = Motor()
    faults: tuple[Fault, ...] = ()
    wait_ready: tuple[str, ...] = ()

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self.period_ns * 1e-9

    @property
    def initial_state(self) -> list[float]:
        """x0 = [q, q'] (rad, rad/s)."""
        return [*self.initial_position, *self.initial_velocity]

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> PlantConfig:
        """Build from the plant's ``{parameter name: value}``; raise ParameterError."""
        gimbal = GimbalParams.from_mapping(
            {k: v for k, v in values.items() if k.startswith('gimbal.')})
        substeps = values['substeps']
        if not _whole(substeps) or not 1 <= substeps <= 1000:
            raise ParameterError(f'substeps must be a whole number in [1, 1000], got {substeps}')
        limit = real('torque_limit', values['torque_limit'])
        if not (math.isfinite(limit) and limit > 0.0):
            raise ParameterError(f'torque_limit must be a positive number of N*m, got {limit}')
        bound = real('max_input_magnitude', values['max_input_magnitude'])
        if not (math.isfinite(bound) and bound >= limit):
            raise ParameterError(
                f'max_input_magnitude ({bound} N*m) must be finite and at least torque_limit '
                f'({limit} N*m)')
        stop_after = real('stop_after', values['stop_after'])
        if not (math.isfinite(stop_after) and stop_after >= 0.0):
            raise ParameterError(f'stop_after must be >= 0 s (0: never), got {stop_after}')
        warn_after = real('lockstep.warn_after', values['lockstep.warn_after'])
        if not (math.isfinite(warn_after) and warn_after > 0.0):
            raise ParameterError(f'lockstep.warn_after must be > 0 s, got {warn_after}')
        try:
            wait_for = check_wait_for(values['lockstep.wait_for'])
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        if values['mode'] == 'lockstep' and not wait_for:
            raise ParameterError('lockstep.wait_for is empty, so a lockstep plant would never '
                                 'step: name the inputs that answer each state, or run in '
                                 'realtime mode')
        min_subscribers = values['lockstep.min_subscribers']
        if not _whole(min_subscribers) or min_subscribers < 0:
            raise ParameterError(f'lockstep.min_subscribers must be a whole number >= 0, '
                                 f'got {min_subscribers}')
        min_law = values.get('lockstep.min_law_subscribers', 0)
        if not _whole(min_law) or min_law < 0:
            raise ParameterError(f'lockstep.min_law_subscribers must be a whole number >= 0, '
                                 f'got {min_law}')
        rate_hz = real('rate_hz', values['rate_hz'])
        period = period_ns(rate_hz)   # refuses a rate that is no rate
        sensors = Sensors.from_values(values)
        sensors.check_rate(rate_hz)
        base = BaseMotion.from_values(values)
        base.check_rate(rate_hz)
        friction = Friction.from_values(values)
        motor = Motor.from_values(values)
        wait_ready = values.get('lockstep.wait_ready', [''])
        if not (isinstance(wait_ready, (list, tuple)) and
                all(isinstance(t, str) for t in wait_ready)):
            raise ParameterError(f'lockstep.wait_ready must be a list of topic names, got '
                                 f'{wait_ready!r}')
        faults = faults_from_values(values)
        for f in faults:
            if f.kind == 'friction_increase' and not friction.static[axis_index(f.axis)] > 0.0:
                raise ParameterError(f'faults: friction_increase on {f.axis}, which has no '
                                     f'friction; set friction.static and friction.coulomb '
                                     f'of that axis')
        return cls(
            gimbal=gimbal, model=check_model(values['model']), mode=check_mode(values['mode']),
            rate_hz=rate_hz, period_ns=period, substeps=int(substeps),
            torque_limit=limit,
            initial_position=axis_vector('initial_position', values['initial_position']),
            initial_velocity=axis_vector('initial_velocity', values['initial_velocity']),
            max_input_magnitude=bound, stop_after=stop_after, wait_for=wait_for,
            warn_after=warn_after, min_subscribers=int(min_subscribers),
            start_delay=_non_negative('lockstep.start_delay', values['lockstep.start_delay']),
            safety=SafetyConfig.from_values(values),
            friction=friction,
            sensors=sensors, min_law_subscribers=int(min_law), base=base, motor=motor,
            faults=faults, wait_ready=tuple(t for t in wait_ready if t))


def integrator_for(cfg: PlantConfig) -> FastPlant | ServoPlant:
    """The plant's integrator: with every model off (no friction, motor or moving base)
    the ideal plant itself, so that everything off is bit for bit the plant before them."""
    if cfg.base.enabled or cfg.friction.enabled or cfg.motor.enabled:
        return ServoPlant(cfg.gimbal, cfg.model, friction=cfg.friction, base=cfg.base,
                          motor=cfg.motor)
    return FastPlant(cfg.gimbal, cfg.model)
