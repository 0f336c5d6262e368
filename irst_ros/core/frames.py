"""The gimbal as a robot description: its URDF and the frame transforms of a state.

Frames, root first: ``world`` (inertial), ``base_link`` (the vehicle; it turns with
the base motion, Rz(psi_b) Ry(theta_b) Rx(phi_b) as in :mod:`irst_ros.core.base`),
then one link per gimbal body, each turned by its joint: ``azimuth_link`` (turret A,
about base z by q1), ``pitch_link`` (yoke B, about A's y by q2), ``roll_link`` (camera
C, about B's x, the optical axis, by q3). The joints are named as the axes
(:data:`irst_ros.core.state.AXES`), so a ``joint_states`` message names them directly.

A stack in another namespace than the default prefixes its frames but ``world`` with
its name (:func:`irst_ros.names.frame_prefix`: ``g2/base_link`` for ``/g2``), in the
transforms and the URDF alike, as robot_state_publisher's ``frame_prefix`` does; so two
gimbals share one world in a 3D view and one ``/tf`` in a bag.

The model's three axes meet at one point (eq 13 has no offsets); the URDF lifts the
turret and the yoke by :data:`JOINT_ORIGINS` only so that the bodies do not overlap in
a 3D view. Those offsets are in both the URDF and the transforms, from this one table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence
from xml.sax.saxutils import quoteattr

from irst_ros.core.params import GimbalParams
from irst_ros.core.state import AXES

WORLD_FRAME = 'world'
BASE_FRAME = 'base_link'
LINK_FRAMES: tuple[str, str, str] = ('azimuth_link', 'pitch_link', 'roll_link')
"""The frame of each gimbal body, in :data:`AXES` order."""

JOINT_AXES: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0),
                                                      (1.0, 0.0, 0.0))
"""Each joint's rotation axis in its parent's frame: azimuth z, pitch y, roll x."""

JOINT_ORIGINS: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.06), (0.0, 0.0, 0.22),
                                                         (0.0, 0.0, 0.0))
"""Each joint's position in its parent's frame (m): display offsets, see the module."""

ROBOT_DESCRIPTION_TOPIC = 'robot_description'
"""The plant's topic of the URDF (std_msgs/String, transient-local), as
robot_state_publisher names it."""

TF_TOPIC = '/tf'
"""Where the frames of each state go (tf2_msgs/TFMessage)."""


@dataclass(frozen=True)
class FrameTransform:
    """``child``'s pose in ``parent``: translation (m, (3,)) and rotation as a unit
    quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


def _about(axis: Sequence[float], angle: float) -> tuple[float, float, float, float]:
    s, c = math.sin(0.5 * angle), math.cos(0.5 * angle)
    return (axis[0] * s, axis[1] * s, axis[2] * s, c)


def _product(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product a * b of (x, y, z, w) quaternions: rotate by b, then by a."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def base_rotation(base_angles: Sequence[float]) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of Rz(psi_b) Ry(theta_b) Rx(phi_b) for ``base_angles`` =
    [roll phi_b, pitch theta_b, yaw psi_b] (rad)."""
    roll, pitch, yaw = (float(v) for v in base_angles)
    return _product(_product(_about((0.0, 0.0, 1.0), yaw), _about((0.0, 1.0, 0.0), pitch)),
                    _about((1.0, 0.0, 0.0), roll))


def frame_transforms(q: Sequence[float], base_angles: Sequence[float] | None = None, *,
                     prefix: str = '') -> list[FrameTransform]:
    """The transforms of every frame for joint angles ``q`` = [q1, q2, q3] (rad) and, on
    a moving base, ``base_angles`` [roll, pitch, yaw] (rad; None: the base is fixed).

    Root first: world -> base_link -> azimuth_link -> pitch_link -> roll_link, every
    frame but world named with ``prefix`` first (see the module).
    """
    if len(q) < 3:
        raise ValueError(f'frame_transforms needs the three joint angles, got {len(q)}')
    base = (0.0, 0.0, 0.0, 1.0) if base_angles is None else base_rotation(base_angles)
    out = [FrameTransform(WORLD_FRAME, prefix + BASE_FRAME, (0.0, 0.0, 0.0), base)]
    parent = prefix + BASE_FRAME
    for child, axis, origin, angle in zip(LINK_FRAMES, JOINT_AXES, JOINT_ORIGINS, q):
        out.append(FrameTransform(parent, prefix + child, origin, _about(axis, float(angle))))
        parent = prefix + child
    return out


# Display geometry (m), per link: URDF visual shapes. The model has no geometry.
_VISUALS = {
    BASE_FRAME: ('<cylinder radius="0.16" length="0.04"/>', (0.0, 0.0, 0.02), (0, 0, 0),
                 'base', (0.35, 0.35, 0.38)),
    'azimuth_link': ('<cylinder radius="0.12" length="0.10"/>', (0.0, 0.0, 0.05), (0, 0, 0),
                     'turret', (0.55, 0.57, 0.60)),
    'pitch_link': ('<box size="0.08 0.30 0.05"/>', (0.0, 0.0, -0.10), (0, 0, 0),
                   'yoke', (0.25, 0.45, 0.70)),
    'roll_link': ('<cylinder radius="0.06" length="0.22"/>', (0.0, 0.0, 0.0),
                  (0.0, math.pi / 2, 0.0), 'camera', (0.85, 0.45, 0.15)),
}


def link_inertia(gimbal: GimbalParams, link: str) -> tuple[float, float, float]:
    """Principal moments (kg m^2) of ``link`` about its frame's x, y, z axes.

    The turret's moments about its transverse axes do not enter eq 13 (it only turns
    about a3 on a fixed base) and are not parameters: the URDF gives a thin disc's,
    I3A / 2 each, which a rigid body can have.
    """
    if link == 'azimuth_link':
        return (gimbal.I3A / 2.0, gimbal.I3A / 2.0, gimbal.I3A)
    if link == 'pitch_link':
        return (gimbal.I1B, gimbal.I2B, gimbal.I3B)
    if link == 'roll_link':
        return (gimbal.I1C, gimbal.I2C, gimbal.I3C)
    raise ValueError(f'no inertia for {link!r}; the gimbal links are {", ".join(LINK_FRAMES)}')


LINK_MASS = 1.0
"""kg, each gimbal link's mass in the URDF: eq 13 has no masses (a balanced gimbal,
every body's centre of mass on the axes' common point), and URDF needs one."""


def _xyz(v: Sequence[float]) -> str:
    return ' '.join(f'{float(c):.17g}' for c in v)


def urdf(gimbal: GimbalParams, *, torque_limits: Sequence[float], max_rate: float,
         name: str = 'irst_gimbal', prefix: str = '') -> str:
    """The gimbal's URDF (XML text).

    Parameters
    ----------
    gimbal : the inertias of each body (their principal moments, kg m^2).
    torque_limits : the torque (N m) each motor can apply, in :data:`AXES` order: each
        joint's ``effort`` limit.
    max_rate : the plant's safety-stop rate (rad/s): each joint's ``velocity`` limit;
        0 (no stop) leaves the joints without a ``<limit>``.
    prefix : put before every link name but world (the frames' prefix, see the module).

    Every joint is ``continuous``: the model has no angle stops.
    """
    if len(torque_limits) != len(AXES):
        raise ValueError(f'urdf needs one torque limit per axis, got {len(torque_limits)}')
    lines = ['<?xml version="1.0"?>', f'<robot name={quoteattr(name)}>',
             f'  <link name="{WORLD_FRAME}"/>']
    for link, (shape, xyz, rpy, material, rgb) in _VISUALS.items():
        lines += [f'  <link name="{prefix}{link}">',
                  '    <visual>',
                  f'      <origin xyz="{_xyz(xyz)}" rpy="{_xyz(rpy)}"/>',
                  f'      <geometry>{shape}</geometry>',
                  f'      <material name="{material}"><color rgba="{_xyz(rgb)} 1"/></material>',
                  '    </visual>']
        if link != BASE_FRAME:
            ixx, iyy, izz = link_inertia(gimbal, link)
            lines += ['    <inertial>',
                      f'      <mass value="{LINK_MASS:g}"/>',
                      f'      <inertia ixx="{ixx:.17g}" ixy="0" ixz="0" iyy="{iyy:.17g}" '
                      f'iyz="0" izz="{izz:.17g}"/>',
                      '    </inertial>']
        lines.append('  </link>')
    lines += ['  <joint name="base" type="fixed">',
              f'    <parent link="{WORLD_FRAME}"/>', f'    <child link="{prefix}{BASE_FRAME}"/>',
              '  </joint>']
    parent = prefix + BASE_FRAME
    for axis, child, direction, origin, limit in zip(AXES, LINK_FRAMES, JOINT_AXES,
                                                     JOINT_ORIGINS, torque_limits):
        lines += [f'  <joint name="{axis}" type="continuous">',
                  f'    <parent link="{parent}"/>', f'    <child link="{prefix}{child}"/>',
                  f'    <origin xyz="{_xyz(origin)}" rpy="0 0 0"/>',
                  f'    <axis xyz="{_xyz(direction)}"/>']
        if max_rate > 0.0:
            lines.append(f'    <limit effort="{float(limit):.17g}" velocity="{max_rate:.17g}"/>')
        lines.append('  </joint>')
        parent = prefix + child
    lines.append('</robot>')
    return '\n'.join(lines) + '\n'


__all__ = ['BASE_FRAME', 'FrameTransform', 'JOINT_AXES', 'JOINT_ORIGINS', 'LINK_FRAMES',
           'LINK_MASS', 'ROBOT_DESCRIPTION_TOPIC', 'TF_TOPIC', 'WORLD_FRAME', 'base_rotation',
           'frame_transforms', 'link_inertia', 'urdf']
