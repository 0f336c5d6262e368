"""Foxglove: the WebSocket bridge's pieces that need no ROS (channels, bag playback)."""

from __future__ import annotations


def default_port() -> int:
    """The viewer's default WebSocket port: its ``port`` default in config/gimbal.yaml
    (Foxglove's own default, 8765)."""
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.names import fqn
    return int(parameters_for([defaults_file()], fqn('viewer'))['port'])
