"""Foxglove: the WebSocket bridge's pieces that need no ROS (channels, bag playback)."""

from __future__ import annotations


def viewer_defaults() -> dict:
    """The viewer node's parameter defaults in config/gimbal.yaml (``port``: Foxglove's
    own default, 8765; ``host``), for the commands that start one."""
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.names import VIEWER, fqn
    return parameters_for([defaults_file()], fqn(VIEWER))
