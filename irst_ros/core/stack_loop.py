"""One gimbal's closed loop as the lockstep stack runs it, with any of the hardware.

Each period ``k`` does what the nodes do between state ``k`` and state ``k + 1``: the
laws (:func:`irst_ros.core.control.control_step`) read state ``k`` as the plan points
them (what the sensors read with the sensors on or a gyro fault, the line of sight on
a moving base, else the true state); the plant applies its faults, clips, adds the
disturbance and advances with the integrator of
:func:`irst_ros.core.plant_config.integrator_for` (friction, motor and moving base
included). In plain floats, as the plant node steps, so it is the stack's loop to the
bit; :func:`irst_ros.core.batch.closed_loop_run` is the same loop for many ideal
gimbals at once.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from irst_ros.core.control import Gains, LawState, control_step
from irst_ros.core.faults import FaultSchedule
from irst_ros.core.inputs import applied_torque
from irst_ros.core.plant_config import PlantConfig, integrator_for
from irst_ros.core.safety import trip_reason
from irst_ros.core.sensors import SensorModel
from irst_ros.core.servo import ServoPlant
from irst_ros.core.state import POSITION, VELOCITY


def run_stack_loop(cfg: PlantConfig, laws: Sequence[Gains], *, steps: int, law_limit: float,
                   damping: Sequence[float], disturbance: NDArray[np.float64] | None = None,
                   observer: Any = None, line_of_sight: bool = False) -> float:
    """Run ``steps`` periods from the plant's initial state.

    Parameters
    ----------
    cfg : the plant's configuration (its faults included)
    laws : azimuth, pitch, roll
    law_limit : the controllers' torque limit (N m)
    damping : each axis' viscous damping the controllers know (N m s/rad), shape (3,)
    disturbance : ndarray, shape (steps, 3), N m, or None
    observer : object with ``add_state(k, x)`` (x shape (6, 1)) and
        ``add_torque(motor, limits)`` (shapes (3, 1)), or None
    line_of_sight : on a moving base, show the observer the line of sight in inertial
        space (heading, elevation, roll and their rates) instead of the joints

    Returns
    -------
    float
        The time (s) the plant's safety stop would have tripped (the run ends there), or
        NaN.
    """
    dt = cfg.dt
    integrator = integrator_for(cfg)
    servo = integrator if isinstance(integrator, ServoPlant) else None
    x = [float(v) for v in cfg.initial_state]
    if servo is not None:
        servo.reset(x, 0.0)
    sensors = SensorModel(cfg.sensors, dt) if cfg.sensors.enabled else None
    schedule = FaultSchedule(cfg.faults, dt)
    measured = sensors is not None or schedule.reads_rate()
    state = [LawState(), LawState(), LawState()]
    none = (0.0, 0.0, 0.0)
    def seen_by_observer() -> NDArray[np.float64]:
        shown = [*servo.los, *servo.los_rate] if line_of_sight and servo is not None else x
        return np.array(shown)[:, None]
    if observer is not None:
        observer.add_state(0, seen_by_observer())
    for k in range(steps):
        seen = [*servo.los, *servo.los_rate] if cfg.base.enabled else x
        if measured:
            angles, rates = (sensors.read(seen) if sensors is not None
                             else (seen[POSITION], seen[VELOCITY]))
            if schedule.reads_rate():
                rates = schedule.at(k).read(rates)
        else:
            angles, rates = seen[POSITION], seen[VELOCITY]
        cmd = []
        for j in range(3):
            torque, state[j], _ = control_step(laws[j], state[j], angles[j], rates[j], dt,
                                               damping[j], law_limit)
            cmd.append(torque)
        limit: float | list[float] = cfg.torque_limit
        if schedule:
            effect = schedule.at(k)
            cmd, limit = effect.motor(cmd, cfg.torque_limit)
            if servo is not None and schedule.changes_friction():
                friction = cfg.friction.scaled(effect.friction)
                if friction != servo.friction:
                    servo.set_friction(friction)
        d = disturbance[k] if disturbance is not None else none
        limited, _ = applied_torque(cmd, none, limit)
        if servo is not None:
            new = servo.step(x, limited, dt, cfg.substeps, t0=k * dt, disturbance=d)
            motor = ([kt * i for kt, i in zip(cfg.motor.torque_constant, servo.current)]
                     if cfg.motor.enabled else limited)
        else:
            u, _ = applied_torque(cmd, d, limit)
            new = integrator.step(x, u, dt, cfg.substeps)
            motor = limited
        if trip_reason(new, cfg.safety.max_rate) is not None:
            return (k + 1) * dt
        x = new
        if observer is not None:
            limits = [limit] * 3 if isinstance(limit, float) else limit
            observer.add_torque(np.array(motor)[:, None], np.array(limits)[:, None])
            observer.add_state(k + 1, seen_by_observer())
    return math.nan
