"""Physical parameters of the three-body gimbal, validated where they enter.

The values themselves live in ``config/gimbal.yaml`` (the one source of truth);
this module only says what a valid set is. Each field's metadata carries its unit,
a one-line description and its admissible range, which the ROS parameter
descriptors are built from, so ``ros2 param set`` and the core refuse the same values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Mapping

from irst_ros.errors import ParameterError, is_real

#: Upper bound for every inertia (kg m^2), damping and stiffness: far above any
#: sensor gimbal, low enough that a typo (1e9) is caught.
PARAM_MAX = 1.0e4

MODELS = ('paper', 'exact')


def _inertia(description: str) -> Any:
    return field(metadata={'unit': 'kg*m^2', 'description': description,
                           'min': 0.0, 'max': PARAM_MAX, 'positive': True})


def _coefficient(unit: str, description: str) -> Any:
    return field(metadata={'unit': unit, 'description': description,
                           'min': 0.0, 'max': PARAM_MAX, 'positive': False})


@dataclass(frozen=True)
class GimbalParams:
    """Principal inertias, viscous damping and bearing stiffness of the gimbal (SI).

    Body A (turret) turns about the inertial z axis (q1, azimuth), body B (yoke)
    about A's y axis (q2, pitch), body C (IR camera) about B's x axis (q3, roll,
    the optical axis). Inertias are principal moments about each body's axes.

    Raises
    ------
    ParameterError
        If a value is not finite, an inertia is not positive, a coefficient is
        negative, or a body's principal moments violate the triangle inequality
        (each no larger than the sum of the other two), which no rigid body can.
    """

    I3A: float = _inertia('turret (A) moment about the azimuth axis a3')
    I1B: float = _inertia('yoke (B) moment about b1')
    I2B: float = _inertia('yoke (B) moment about the pitch axis b2')
    I3B: float = _inertia('yoke (B) moment about b3')
    I1C: float = _inertia('camera (C) moment about the roll (optical) axis c1')
    I2C: float = _inertia('camera (C) moment about c2')
    I3C: float = _inertia('camera (C) moment about c3')
    c1: float = _coefficient('N*m*s/rad', 'azimuth viscous damping')
    c2: float = _coefficient('N*m*s/rad', 'pitch viscous damping')
    c3: float = _coefficient('N*m*s/rad', 'roll viscous damping')
    k2: float = _coefficient('N*m/rad', 'pitch bearing stiffness')
    k3: float = _coefficient('N*m/rad', 'roll bearing stiffness')

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not is_real(value):
                raise ParameterError(
                    f'gimbal.{f.name} must be a number, got {value!r}')
            if not math.isfinite(value):
                raise ParameterError(f'gimbal.{f.name} must be finite, got {value}')
            lo, hi = f.metadata['min'], f.metadata['max']
            if f.metadata['positive'] and value <= lo:
                raise ParameterError(
                    f'gimbal.{f.name} = {value} {f.metadata["unit"]}: an inertia must be '
                    f'positive')
            if value < lo or value > hi:
                raise ParameterError(
                    f'gimbal.{f.name} = {value} {f.metadata["unit"]} is outside '
                    f'[{lo}, {hi}]')
            object.__setattr__(self, f.name, float(value))
        # Body A enters only through I3A; B and C through all three moments.
        for body in ('B', 'C'):
            moments = [getattr(self, f'I{i}{body}') for i in (1, 2, 3)]
            for i in range(3):
                others = sum(moments) - moments[i]
                # Relative slack: a thin rod or a flat plate sits exactly on the bound.
                if moments[i] > others * (1.0 + 1e-12):
                    raise ParameterError(
                        f'gimbal.I{i + 1}{body} = {moments[i]} kg*m^2 exceeds the sum of '
                        f'the other two moments of body {body} ({others}); no rigid body '
                        f'has such principal inertias (each must be <= the sum of the '
                        f'other two)')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> GimbalParams:
        """Build from ``{'I3A': ..., ...}``; keys may carry a ``gimbal.`` prefix.

        Raises
        ------
        ParameterError
            If a key is missing or unknown, or a value is invalid.
        """
        names = {f.name for f in fields(cls)}
        plain = {k.removeprefix('gimbal.'): v for k, v in values.items()}
        unknown = sorted(set(plain) - names)
        if unknown:
            raise ParameterError(
                f'unknown gimbal parameter(s): {", ".join("gimbal." + u for u in unknown)}; '
                f'known: {", ".join(sorted(names))}')
        missing = sorted(names - set(plain))
        if missing:
            raise ParameterError(
                f'missing gimbal parameter(s): {", ".join("gimbal." + m for m in missing)}')
        return cls(**plain)

    @classmethod
    def default(cls) -> GimbalParams:
        """The design gimbal: the ``gimbal.*`` values of ``config/gimbal.yaml``, which every
        node starts from (read at the call, with PyYAML; this module imports without it)."""
        from irst_ros.config import defaults_file, parameters_for
        from irst_ros.names import PLANT, fqn
        values = parameters_for([defaults_file()], fqn(PLANT))
        return cls.from_mapping({k: v for k, v in values.items() if k.startswith('gimbal.')})

    def with_values(self, **changes: float) -> GimbalParams:
        """Return a validated copy with some values changed."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        """Return ``{'I3A': ..., ...}`` in field order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @property
    def pitch_inertia(self) -> float:
        """In2 = I2B + I2C, the pitch inertia of eq 33 (kg m^2)."""
        return self.I2B + self.I2C

    @property
    def azimuth_inertia(self) -> float:
        """In3 = I3A + I3B + I3C, the azimuth inertia at q2 = 0 (kg m^2), eq 33."""
        return self.I3A + self.I3B + self.I3C

    @property
    def inertia_difference(self) -> float:
        """D = I1B + I1C - I3B - I3C (kg m^2); eq 23 decouples pitch when D = 0."""
        return self.I1B + self.I1C - self.I3B - self.I3C

    @property
    def damping(self) -> tuple[float, float, float]:
        """(c1, c2, c3) in N m s/rad."""
        return (self.c1, self.c2, self.c3)


def real(name: str, value: Any) -> float:
    """Return ``value`` as a finite float, or raise ParameterError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{name} must be a number, got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f'{name} must be finite, got {value!r}')
    return v


def axis_vector(name: str, value: Any) -> tuple[float, float, float]:
    """Return ``value`` as three finite floats [azimuth, pitch, roll], or raise
    ParameterError naming ``name``."""
    try:
        items = list(value)
    except TypeError:
        raise ParameterError(f'{name} must be three numbers, got {value!r}') from None
    if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in items):
        raise ParameterError(f'{name} must be three numbers, got {value!r}')
    v = tuple(float(x) for x in items)
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ParameterError(f'{name} must be three finite numbers [azimuth, pitch, roll], '
                             f'got {list(value)!r}')
    return v  # type: ignore[return-value]


def check_model(model: str) -> str:
    """Return ``model`` if it names a dynamics variant, else raise ParameterError."""
    if model not in MODELS:
        raise ParameterError(
            f'model must be one of {", ".join(MODELS)}, got {model!r}')
    return model
