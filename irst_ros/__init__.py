"""Emulation, tuning and analysis of a three-axis stabilized IRST gimbal servo (ROS 2 Jazzy)."""

__version__ = '0.1.0'
