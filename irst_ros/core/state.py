"""The one definition of the state layout and the axis order.

State vector ``x = [q1, q2, q3, q1', q2', q3']`` (rad, rad/s): azimuth, pitch, roll
angles, then their rates. Inputs ``u = [M_A, M_B, M_C]`` (N m) in the same axis order.
"""

from __future__ import annotations

AXES: tuple[str, str, str] = ('azimuth', 'pitch', 'roll')
"""Axis names in state order; also ``JointState.name``."""

N_AXES = 3
N_STATE = 6

POSITION = slice(0, 3)
"""``x[POSITION]`` is q = [q1, q2, q3] (rad)."""
VELOCITY = slice(3, 6)
"""``x[VELOCITY]`` is q' = [q1', q2', q3'] (rad/s)."""

AZIMUTH, PITCH, ROLL = 0, 1, 2

ANGLE: dict[str, int] = {a: i for i, a in enumerate(AXES)}
"""``x[ANGLE['pitch']]`` is q2 (rad): each axis' angle in the state."""
RATE: dict[str, int] = {a: N_AXES + i for i, a in enumerate(AXES)}
"""``x[RATE['azimuth']]`` is q1' (rad/s): each axis' rate in the state."""


def axis_index(axis: str) -> int:
    """Return the state index of ``axis`` ('azimuth', 'pitch' or 'roll')."""
    try:
        return AXES.index(axis)
    except ValueError:
        raise ValueError(f'axis must be one of {", ".join(AXES)}, got {axis!r}') from None
