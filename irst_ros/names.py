"""The stack's names, once: its namespace, the node names it gives, the state topic.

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


def controller_name(axis: str) -> str:
    """The node name of ``axis``' controller: ``pitch_controller``."""
    return f'{axis}_controller'


CONTROLLER_NAMES: tuple[str, ...] = tuple(controller_name(a) for a in AXES)
"""Every axis' controller, in :data:`AXES` order."""


def fqn(name: str, namespace: str = NAMESPACE) -> str:
    """The fully qualified name of a node or topic ``name`` in ``namespace``
    (``plant`` -> ``/irst/plant``); an absolute name stays as it is."""
    return name if name.startswith('/') else f'{namespace.rstrip("/")}/{name}'


__all__ = ['CONTROLLER_NAMES', 'NAMESPACE', 'STATE_TOPIC', 'controller_name', 'fqn']
