"""The stack's names, once: its namespace, its nodes' names, the state topic, the frames'
prefix.

A node's name is also its label in a scenario's ``nodes`` and in ``--leave-out``, and,
but for the controllers (one ``controller`` executable, three nodes), its executable's
name (:data:`irst_ros.entry.MODULES`). Each other topic is named once beside the code
that gives it meaning: the plant's inputs and the monitor's outputs in
:mod:`irst_ros.core.inputs`, ``plant/status`` in :mod:`irst_ros.core.plant_status`, the
frames in :mod:`irst_ros.core.frames`, and so on; the README's table lists them all.

Every node uses relative names within its namespace (``-r __ns:=/g2`` moves a whole
stack); the tools that name a node or a topic from outside build them here, so the
spelling lives in one place. No ROS import: the tools and the tests use it too.
"""

from __future__ import annotations

from irst_ros.core.state import AXES

NAMESPACE = '/irst'
"""The stack's default namespace."""

STATE_TOPIC = 'joint_states'
"""The plant's states (sensor_msgs/JointState), relative to the namespace."""

PLANT = 'plant'
"""The plant simulator node."""
DISTURBANCE = 'disturbance'
"""The disturbance injector node."""
MONITOR = 'stability_monitor'
"""The stability monitor node."""
RECORDER = 'recorder'
"""The MCAP recorder node."""
VIEWER = 'viewer'
"""The Foxglove bridge node (``irst view``, ``irst up --view``)."""
REPLAY = 'replay'
"""The bag replay node."""


def controller_name(axis: str) -> str:
    """The node name of ``axis``' controller: ``pitch_controller``."""
    return f'{axis}_controller'


CONTROLLER_NAMES: tuple[str, ...] = tuple(controller_name(a) for a in AXES)
"""Every axis' controller, in :data:`AXES` order."""


def fqn(name: str, namespace: str = NAMESPACE) -> str:
    """The fully qualified name of a node or topic ``name`` in ``namespace``
    (``plant`` -> ``/irst/plant``); an absolute name stays as it is."""
    return name if name.startswith('/') else f'{namespace.rstrip("/")}/{name}'


def frame_prefix(namespace: str = NAMESPACE) -> str:
    """The prefix of a stack's frame names (:mod:`irst_ros.core.frames`): none for the
    default namespace, the namespace's own name otherwise (``/g2`` -> ``g2/``), so that
    two gimbals' frames never share a name."""
    name = namespace.strip('/')
    return '' if namespace.rstrip('/') == NAMESPACE or not name else name + '/'


__all__ = ['CONTROLLER_NAMES', 'DISTURBANCE', 'MONITOR', 'NAMESPACE', 'PLANT', 'RECORDER',
           'REPLAY', 'STATE_TOPIC', 'VIEWER', 'controller_name', 'fqn', 'frame_prefix']
