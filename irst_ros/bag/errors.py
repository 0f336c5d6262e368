"""Errors of the bag tools."""

from irst_ros.errors import IrstError


class BagError(IrstError):
    """A bag cannot be written, read or recovered; the message says which and why."""
