"""The plant's validated configuration, built from its ROS parameters."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from irst_ros.core.base import BaseMotion
from irst_ros.core.faults import FAULT_KINDS, Fault, faults_from_values
from irst_ros.core.fast import FastPlant
from irst_ros.core.friction import Friction
from irst_ros.core.motor import Motor
from irst_ros.core.inputs import check_wait_for
from irst_ros.core.params import GimbalParams, axis_vector, check_model, real
from irst_ros.core.safety import SafetyConfig
from irst_ros.core.schema import RATE_RANGE_HZ, SHARED_SPECS, ParamSpec, check_values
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
    lo, hi = RATE_RANGE_HZ
    if not (math.isfinite(rate_hz) and lo <= rate_hz <= hi):
        raise ParameterError(f'rate_hz must be in [{lo:g}, {hi:g}] Hz, got {rate_hz}')
    return int(round(1.0e9 / rate_hz))


PLANT_SPECS = [
    *SHARED_SPECS,
    ParamSpec('substeps', 'RK4 steps per control period', 1, 1000, kind='integer'),
    ParamSpec('initial_position', 'q(0) = [azimuth, pitch, roll] (rad); used by reset',
              kind='double_array'),
    ParamSpec('initial_velocity', "q'(0) (rad/s); used by reset", kind='double_array'),
    ParamSpec('max_input_magnitude', 'inputs larger than this (N*m) are refused as garbage',
              1e-6, 1.0e9),
    ParamSpec('stop_after', 'simulated time (s) after which the plant exits; 0 runs forever',
              0.0, 1.0e9),
    ParamSpec('start_paused', 'hold state 0 until ~/set_paused false (or ~/step)',
              read_only=True, kind='bool'),
    ParamSpec('step_count', 'control periods one ~/step call advances while paused', 1, 1e6,
              kind='integer'),
    ParamSpec('lockstep.wait_for', 'input topics the plant waits for each lockstep step',
              read_only=True, kind='string_array'),
    ParamSpec('lockstep.min_subscribers', 'hold state 0 until this many joint_states readers '
              'are matched, so a recorder sees every step (realtime too)', 0, 1000,
              read_only=True, kind='integer'),
    ParamSpec('lockstep.min_law_subscribers', 'with sensors or a moving base, also hold '
              'state 0 until this many readers of what the laws read (measured/joint_states '
              'or inertial/joint_states) are matched', 0, 1000, read_only=True, kind='integer'),
    ParamSpec('lockstep.min_output_subscribers', "also hold state 0 until each of the plant's "
              'other streams (motor current, friction, base motion) has this many readers '
              'matched (a recorder)', 0, 1000, read_only=True, kind='integer'),
    ParamSpec('motor.torque_constant', 'motor torque per amp of each axis (N*m/A, > 0)',
              kind='double_array'),
    ParamSpec('motor.current_limit', 'amplifier current limit of each axis (A; 0: none)',
              kind='double_array'),
    ParamSpec('motor.bandwidth_hz', 'current-loop bandwidth of each axis (Hz; 0: the current '
              'follows at once)', kind='double_array'),
    ParamSpec('base.amplitude', "sine angle of the base's roll, pitch and yaw (rad, >= 0; "
              'all 0 with no sea: a fixed base)', kind='double_array'),
    ParamSpec('base.frequency_hz', 'frequency of each base sine (Hz, > 0)',
              kind='double_array'),
    ParamSpec('base.phase', 'phase of each base sine (rad)', kind='double_array'),
    ParamSpec('base.sea_rms', 'RMS angle of the seeded sea motion of each base axis (rad)',
              kind='double_array'),
    ParamSpec('base.sea_peak_hz', 'peak of the sea spectrum of each base axis (Hz, > 0)',
              kind='double_array'),
    ParamSpec('base.sea_seed', "seed of the sea motion's phases", 0, 2**31 - 1,
              kind='integer'),
    ParamSpec('lockstep.wait_ready', "topics that must each deliver a message before "
              "state 0 (std_msgs/Empty, transient-local; [''] none): the recorder's "
              'recorder/ready', read_only=True, kind='string_array'),
    ParamSpec('lockstep.start_delay', 'wall time (s) between the readers matching and state 0 '
              '(discovery is asymmetric: each reader must match the plant back)', 0.0, 60.0,
              read_only=True),
    ParamSpec('lockstep.retransmit_after', 'wall time (s) a state stands unanswered (or '
              'paused) before it is sent again: a node that joined late never had it; '
              'every reader drops a repeated stamp', 1e-3, 1.0e6),
    ParamSpec('lockstep.warn_after', 'wall time (s) waiting for an input before it is reported',
              1e-3, 1.0e6),
    ParamSpec('friction.coulomb', 'sliding friction of each axis beyond the viscous c '
              '(N*m, >= 0)', kind='double_array'),
    ParamSpec('friction.static', 'breakaway torque of each axis (N*m, >= coulomb; all 0: no '
              'friction, the ideal plant)', kind='double_array'),
    ParamSpec('friction.stribeck_velocity', 'rate over which the friction falls from static '
              'to Coulomb (rad/s, > 0)', kind='double_array'),
    ParamSpec('sensors.enabled', 'publish what the sensors read on measured/joint_states '
              '(controllers read it when the plan says so)', kind='bool'),
    ParamSpec('sensors.noise_density', 'gyro white noise: sqrt of its one-sided PSD '
              '(rad/s/sqrt(Hz), >= 0)', kind='double_array'),
    ParamSpec('sensors.bias', 'gyro bias at the start (rad/s)', kind='double_array'),
    ParamSpec('sensors.bias_walk', 'gyro rate random walk (rad/s/sqrt(s), >= 0)',
              kind='double_array'),
    ParamSpec('sensors.bandwidth_hz', 'gyro first-order bandwidth (Hz; 0: no lag; below '
              'rate_hz / 2)', kind='double_array'),
    ParamSpec('sensors.delay_periods', 'gyro delay in whole control periods', 0, 1000,
              kind='integer'),
    ParamSpec('sensors.counts_per_rev', 'encoder counts per revolution (0: exact angle)',
              kind='double_array'),
    ParamSpec('sensors.seed', 'gyro noise seed (axis i draws from seed + i)', 0, 2**31 - 1,
              kind='integer'),
    ParamSpec('faults.kind', f'scheduled faults, one of {", ".join(FAULT_KINDS)} per entry '
              "(['']: none)", read_only=True, kind='string_array'),
    ParamSpec('faults.axis', "each fault's axis", read_only=True, kind='string_array'),
    ParamSpec('faults.start', "each fault's start (s, simulated)", read_only=True,
              kind='double_array'),
    ParamSpec('faults.end', "each fault's end (s; .inf: to the end)", read_only=True,
              kind='double_array'),
    ParamSpec('faults.value', "each fault's value: gyro_bias rad/s, torque_limit N*m, "
              'friction_increase a factor', read_only=True, kind='double_array'),
    ParamSpec('safety.command_timeout', 'realtime: an axis whose newest torque_cmd is older '
              'than this (s) gets the safe torque; 0 disables', 0.0, 1.0e6),
    ParamSpec('safety.torque', 'safe torque: zero (motors off) or brake (-brake_gain * rate)',
              kind='string'),
    ParamSpec('safety.brake_gain', 'brake of the safe torque (N*m*s/rad)', 0.0, 1.0e6),
    ParamSpec('safety.max_rate', 'a rate above this (rad/s) latches a safety stop; 0 disables',
              0.0, 1.0e6),
]
"""The plant's parameters: the one statement of their types and ranges."""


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
    min_output_subscribers: int = 0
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
        """Build from the plant's ``{parameter name: value}``; raise ParameterError.

        Types and ranges are :data:`PLANT_SPECS`'; what follows checks what no range can
        say (one value against another, the models' own rules)."""
        check_values(values, PLANT_SPECS)
        gimbal = GimbalParams.from_mapping(
            {k: v for k, v in values.items() if k.startswith('gimbal.')})
        substeps = int(values['substeps'])
        limit = float(values['torque_limit'])
        bound = real('max_input_magnitude', values['max_input_magnitude'])
        if not (math.isfinite(bound) and bound >= limit):
            raise ParameterError(
                f'max_input_magnitude ({bound} N*m) must be finite and at least torque_limit '
                f'({limit} N*m)')
        stop_after = float(values['stop_after'])
        warn_after = float(values['lockstep.warn_after'])
        try:
            wait_for = check_wait_for(values['lockstep.wait_for'])
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        if values['mode'] == 'lockstep' and not wait_for:
            raise ParameterError('lockstep.wait_for is empty, so a lockstep plant would never '
                                 'step: name the inputs that answer each state, or run in '
                                 'realtime mode')
        min_subscribers = int(values['lockstep.min_subscribers'])
        min_law = int(values['lockstep.min_law_subscribers'])
        min_output = int(values['lockstep.min_output_subscribers'])
        rate_hz = float(values['rate_hz'])
        period = period_ns(rate_hz)
        sensors = Sensors.from_values(values)
        sensors.check_rate(rate_hz)
        base = BaseMotion.from_values(values)
        base.check_rate(rate_hz)
        friction = Friction.from_values(values)
        motor = Motor.from_values(values)
        wait_ready = values['lockstep.wait_ready']
        faults = faults_from_values(values)
        for f in faults:
            if f.kind == 'friction_increase' and not friction.static[axis_index(f.axis)] > 0.0:
                raise ParameterError(f'faults: friction_increase on {f.axis}, which has no '
                                     f'friction; set friction.static and friction.coulomb '
                                     f'of that axis')
        return cls(
            gimbal=gimbal, model=check_model(values['model']), mode=check_mode(values['mode']),
            rate_hz=rate_hz, period_ns=period, substeps=substeps,
            torque_limit=limit,
            initial_position=axis_vector('initial_position', values['initial_position']),
            initial_velocity=axis_vector('initial_velocity', values['initial_velocity']),
            max_input_magnitude=bound, stop_after=stop_after, wait_for=wait_for,
            warn_after=warn_after, min_subscribers=min_subscribers,
            start_delay=float(values['lockstep.start_delay']),
            safety=SafetyConfig.from_values(values),
            friction=friction,
            sensors=sensors, min_law_subscribers=min_law, min_output_subscribers=min_output,
            base=base, motor=motor,
            faults=faults, wait_ready=tuple(t for t in wait_ready if t))


def integrator_for(cfg: PlantConfig) -> FastPlant | ServoPlant:
    """The plant's integrator: with every model off (no friction, motor or moving base)
    the ideal plant itself, so that everything off is bit for bit the plant before them."""
    if cfg.base.enabled or cfg.friction.enabled or cfg.motor.enabled:
        return ServoPlant(cfg.gimbal, cfg.model, friction=cfg.friction, base=cfg.base,
                          motor=cfg.motor)
    return FastPlant(cfg.gimbal, cfg.model)
