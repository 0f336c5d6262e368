"""The exception family of irst_ros: one root, a subclass per concern."""


class IrstError(Exception):
    """Root of every error irst_ros raises on purpose."""


class ParameterError(IrstError, ValueError):
    """A gimbal, controller or scenario parameter has an impossible value."""


class ConfigError(IrstError):
    """A parameter file cannot be read or does not describe a valid configuration."""


def is_real(value: object) -> bool:
    """True for a real number a parameter may hold: Python's or numpy's ints and floats
    (np.float32, np.int64, ...), not a bool (a flag given where a number belongs; numpy's
    bool is not a numbers.Real)."""
    import numbers
    return isinstance(value, numbers.Real) and not isinstance(value, bool)
