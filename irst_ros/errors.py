"""The exception family of irst_ros: one root, a subclass per concern."""


class IrstError(Exception):
    """Root of every error irst_ros raises on purpose."""


class ParameterError(IrstError, ValueError):
    """A gimbal, controller or scenario parameter has an impossible value."""


class ConfigError(IrstError):
    """A parameter file cannot be read or does not describe a valid configuration."""
