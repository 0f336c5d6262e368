"""Per-axis (SISO) control laws as pure step functions.

Each law maps one axis' measured angle and rate, its gains and its own state
(an integrator) to a torque, saturated at the motor limit:

``velocity_feedback``
    The paper's eq 30, ``torque = k_v * q'`` (positive feedback: the axis' net
    damping becomes c - k_v; case I/II/III for k_v =, <, > c).
``rate_pi``
    Hold the axis rate at ``rate_setpoint``: viscous feed-forward ``c * rate_setpoint``
    plus ``kp * e + ki * integral(e)`` with ``e = rate_setpoint - q'``; conditional
    integration stops the integrator winding up while the output is saturated.
``position_pd``
    Hold the angle at ``setpoint``: ``kp * e - kd * q' + ki * integral(e)`` with
    ``e = setpoint - q``, the same anti-windup.

Every law adds ``feedforward`` (a constant torque, N m), which also makes an open-loop
axis: ``velocity_feedback`` with ``k_v = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

from irst_ros.core.params import GimbalParams, check_model, real
from irst_ros.core.schema import (
    ANSWER_READERS, HARDWARE_SPECS, SHARED_SPECS, ParamSpec, check_values)
from irst_ros.core.state import AXES, axis_index
from irst_ros.errors import ParameterError, is_real

LAWS = ('velocity_feedback', 'rate_pi', 'position_pd')

GAIN_MAX = 1.0e4


@dataclass(frozen=True)
class Gains:
    """Gains and setpoints of one axis (SI).

    Attributes
    ----------
    law : str
        One of :data:`LAWS`.
    k_v : float
        Velocity feedback gain of eq 30 (N m s/rad); may be negative (damping).
    kp, ki, kd : float
        PI/PD gains: for ``rate_pi`` kp in N m s/rad and ki in N m/rad; for
        ``position_pd`` kp in N m/rad, ki in N m/(rad s), kd in N m s/rad. >= 0.
    setpoint : float
        Angle setpoint of ``position_pd`` (rad).
    rate_setpoint : float
        Rate setpoint of ``rate_pi`` (rad/s).
    feedforward : float
        Constant torque added to the law's output (N m).
    """

    law: str
    k_v: float
    kp: float
    ki: float
    kd: float
    setpoint: float
    rate_setpoint: float
    feedforward: float

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ParameterError(f'law must be one of {", ".join(LAWS)}, got {self.law!r}')
        for f in fields(self):
            if f.name == 'law':
                continue
            value = getattr(self, f.name)
            if not is_real(value):
                raise ParameterError(f'{f.name} must be a number, got {value!r}')
            if not math.isfinite(value):
                raise ParameterError(f'{f.name} must be finite, got {value}')
            if abs(value) > GAIN_MAX:
                raise ParameterError(f'{f.name} = {value} is beyond +/-{GAIN_MAX:g}')
            if f.name in ('kp', 'ki', 'kd') and value < 0.0:
                raise ParameterError(f'{f.name} must be >= 0 (it is a magnitude), got {value}')
            object.__setattr__(self, f.name, float(value))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Gains:
        """Build from a controller's parameters (extra keys are ignored)."""
        try:
            return cls(**{f.name: values[f.name] for f in fields(cls)})
        except KeyError as exc:
            raise ParameterError(f'missing controller parameter {exc.args[0]!r}') from None

    @classmethod
    def velocity_feedback(cls, *, k_v: float, feedforward: float = 0.0) -> Gains:
        """The paper's eq 30, torque = k_v q' (+ feedforward); k_v in N m s/rad."""
        return cls('velocity_feedback', k_v, 0.0, 0.0, 0.0, 0.0, 0.0, feedforward)

    @classmethod
    def rate_pi(cls, *, kp: float, ki: float = 0.0, rate_setpoint: float = 0.0,
                feedforward: float = 0.0) -> Gains:
        """Rate PI: kp (N m s/rad), ki (N m/rad), rate_setpoint (rad/s)."""
        return cls('rate_pi', 0.0, kp, ki, 0.0, 0.0, rate_setpoint, feedforward)

    @classmethod
    def position_pd(cls, *, kp: float, kd: float, ki: float = 0.0, setpoint: float = 0.0,
                    feedforward: float = 0.0) -> Gains:
        """Position PD(+I): kp (N m/rad), kd (N m s/rad), ki (N m/(rad s)), setpoint (rad)."""
        return cls('position_pd', 0.0, kp, ki, kd, setpoint, 0.0, feedforward)

    def with_values(self, **changes: Any) -> Gains:
        """Return a validated copy with some values changed."""
        return Gains(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})


OPEN_LOOP = Gains('velocity_feedback', 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
"""An axis with no controller: zero torque."""


@dataclass(frozen=True)
class LawState:
    """State a law carries between samples: the integral of its error."""

    integral: float = 0.0


def law_output(gains: Any, q: Any, qd: Any, integral: Any, damping: Any
               ) -> tuple[Any, Any, Any]:
    """The law's unsaturated torque (N m), its error and its integral gain: the laws
    written once, in plain arithmetic, for one axis (floats, :func:`control_step`) or
    many gimbals at once (arrays, :func:`irst_ros.core.batch.closed_loop_run`).

    ``gains``: a :class:`Gains` or anything with its attributes (e.g. a
    :class:`~irst_ros.core.batch.LawBatch`); ``q``, ``qd``: the axis' angle (rad) and
    rate (rad/s); ``integral``: the integral of the error so far; ``damping``: the
    axis' c_i (N m s/rad), for ``rate_pi``'s feed-forward. For velocity feedback the
    error and the integral gain are 0.
    """
    if gains.law == 'velocity_feedback':
        raw, error, ki = gains.k_v * qd, 0.0, 0.0
    elif gains.law == 'rate_pi':
        error, ki = gains.rate_setpoint - qd, gains.ki
        raw = damping * gains.rate_setpoint + gains.kp * error + ki * integral
    else:
        error, ki = gains.setpoint - q, gains.ki
        raw = gains.kp * error - gains.kd * qd + ki * integral
    return raw + gains.feedforward, error, ki


def control_step(gains: Gains, state: LawState, q: float, qd: float, dt: float,
                 damping: float, torque_limit: float) -> tuple[float, LawState, bool]:
    """Compute one axis' torque for one sample.

    Parameters
    ----------
    gains : Gains
    state : LawState
        The law's state after the previous sample.
    q, qd : float
        Measured angle (rad) and rate (rad/s) of this axis.
    dt : float
        Time since the previous sample (s), used by the integrator.
    damping : float
        The axis' viscous damping c_i (N m s/rad), for ``rate_pi``'s feed-forward.
    torque_limit : float
        Motor limit (N m).

    Returns
    -------
    torque : float
        Saturated torque command (N m).
    state : LawState
        The state to pass to the next sample.
    saturated : bool
        True when the unsaturated output exceeded the limit.
    """
    integral = state.integral
    raw, error, ki = law_output(gains, q, qd, integral, damping)
    torque = min(max(raw, -torque_limit), torque_limit)
    saturated = torque != raw
    # Conditional integration: do not integrate an error that pushes further into the limit.
    if ki > 0.0 and not (saturated and error * raw > 0.0):
        integral += error * dt
    return torque, LawState(integral), saturated


TUNABLE = ('k_v', 'kp', 'ki', 'kd', 'setpoint', 'rate_setpoint', 'feedforward')
"""Gains a ``<axis>/tune/<gain>`` topic may set."""


CONTROLLER_SPECS = [
    *SHARED_SPECS,
    *HARDWARE_SPECS,
    ANSWER_READERS,
    ParamSpec('axis', 'axis this controller drives: azimuth, pitch or roll', read_only=True,
              kind='string'),
    ParamSpec('law', 'control law: velocity_feedback, rate_pi or position_pd', kind='string'),
    ParamSpec('state_topic', 'the JointState the law reads: joint_states (the true state), '
              "measured/joint_states (the plant's sensors) or inertial/joint_states (inertial "
              'axis angles and rates on a moving base)', read_only=True, kind='string'),
    ParamSpec('k_v', "velocity feedback gain of eq 30, torque = k_v * q' (N*m*s/rad)",
              -GAIN_MAX, GAIN_MAX),
    ParamSpec('kp', 'proportional gain (rate_pi: N*m*s/rad; position_pd: N*m/rad)',
              0.0, GAIN_MAX),
    ParamSpec('ki', 'integral gain (rate_pi: N*m/rad; position_pd: N*m/(rad*s))',
              0.0, GAIN_MAX),
    ParamSpec('kd', 'position_pd rate gain (N*m*s/rad)', 0.0, GAIN_MAX),
    ParamSpec('setpoint', 'position_pd angle setpoint (rad)', -1e3, 1e3),
    ParamSpec('rate_setpoint', 'rate_pi rate setpoint (rad/s)', -1e3, 1e3),
    ParamSpec('feedforward', 'constant torque added to the law (N*m)', -GAIN_MAX, GAIN_MAX),
    ParamSpec('tuning_enabled', 'accept gains on <axis>/tune/<gain> topics', kind='bool'),
    ParamSpec('allow_unstable', 'accept gains whose predicted closed loop is unstable',
              kind='bool'),
    ParamSpec('min_phase_margin_deg', 'stability gate floor: refuse gains that leave any '
              "axis' sampled loop less phase margin (deg; 0 is off)", 0.0, 180.0),
    ParamSpec('min_gain_margin_db', 'stability gate floor: refuse gains that leave any '
              "axis' sampled loop less gain margin (dB, in magnitude; 0 is off)", 0.0, 100.0),
    ParamSpec('operating_point.time_constant',
              'lag (s) of the operating point the stability gate predicts at', 1e-3, 1e3),
    ParamSpec('on_law_error', 'when the law raises (a bug): stop (the node ends, and the '
              'run with it) or skip (the state goes unanswered and the plant loses the axis)',
              kind='string'),
]
"""A controller's parameters: the one statement of their types and ranges."""

LAW_ERROR_ACTIONS = ('stop', 'skip')
"""What a controller does when its law raises: ``stop`` raises on (its process ends; a
lockstep run stops with the node named), ``skip`` leaves that state unanswered and runs
on (in realtime the plant then brakes the axis, and the nodes sharing the process are
untouched). The plan sets ``skip`` in realtime, ``stop`` in lockstep."""


@dataclass(frozen=True)
class ControllerConfig:
    """One axis controller's validated configuration (SI units as in :class:`Gains`)."""

    axis: str
    gains: Gains
    gimbal: GimbalParams
    model: str
    damping: float
    torque_limit: float
    period: float
    tuning_enabled: bool
    allow_unstable: bool
    min_phase_margin_deg: float = 0.0
    min_gain_margin_db: float = 0.0
    state_topic: str = 'joint_states'
    on_law_error: str = 'stop'
    """One of :data:`LAW_ERROR_ACTIONS`."""
    hardware: Any = None
    """The plant's linear hardware (a LoopHardware) the gate analyses the loop with."""

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> ControllerConfig:
        """Build from a controller node's ``{parameter: value}``; raise ParameterError.

        Types and ranges are :data:`CONTROLLER_SPECS`'; what follows checks the rest."""
        from irst_ros.core.plant_config import period_ns
        check_values(values, CONTROLLER_SPECS)
        axis = values['axis']
        if axis not in AXES:
            raise ParameterError(
                f'axis must be one of {", ".join(AXES)}, got {axis!r} (pass -p axis:=pitch, '
                f'or name the node <axis>_controller)')
        gimbal = GimbalParams.from_mapping(
            {k: v for k, v in values.items() if k.startswith('gimbal.')})
        limit = float(values['torque_limit'])
        from irst_ros.core.base import INERTIAL_TOPIC
        from irst_ros.core.loops import LoopHardware
        from irst_ros.core.sensors import MEASURED_TOPIC
        hardware = LoopHardware.from_values(values)
        state_topic = values['state_topic']
        if state_topic not in ('joint_states', MEASURED_TOPIC, INERTIAL_TOPIC):
            raise ParameterError(
                f'state_topic must be joint_states (the true state), {MEASURED_TOPIC} (what '
                f'the sensors read) or {INERTIAL_TOPIC} (inertial axis angles and rates, on '
                f'a moving base), got {state_topic!r}')
        on_law_error = values['on_law_error']
        if on_law_error not in LAW_ERROR_ACTIONS:
            raise ParameterError(f'on_law_error must be one of {", ".join(LAW_ERROR_ACTIONS)}, '
                                 f'got {on_law_error!r}')
        return cls(axis=axis, gains=Gains.from_mapping(values), gimbal=gimbal,
                   model=check_model(values['model']),
                   damping=gimbal.damping[axis_index(axis)], torque_limit=limit,
                   period=period_ns(real('rate_hz', values['rate_hz'])) * 1e-9,
                   tuning_enabled=bool(values['tuning_enabled']),
                   allow_unstable=bool(values['allow_unstable']),
                   min_phase_margin_deg=real('min_phase_margin_deg',
                                             values['min_phase_margin_deg']),
                   min_gain_margin_db=real('min_gain_margin_db', values['min_gain_margin_db']),
                   state_topic=state_topic, on_law_error=on_law_error, hardware=hardware)
