"""Whether DDS security (SROS2 enclaves) can work with the middleware installed."""

from __future__ import annotations

import os
from pathlib import Path

from irst_ros.errors import IrstError


def fastdds_library() -> Path | None:
    """The Fast DDS library on the ament prefix path (or the venv's lib/), if any."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in prefixes:
        for name in ('libfastrtps.so', 'libfastdds.so'):
            found = sorted(Path(prefix, 'lib').glob(f'{name}*'))
            if found:
                return found[-1]
    return None


def dds_security_available(library: Path | None = None) -> bool:
    """True if the Fast DDS library was built with the security plugins (PKI-DH
    authentication, access control), which SROS2 enclaves need."""
    library = library or fastdds_library()
    if library is None:
        return False
    return b'DDS:Auth:PKI-DH' in library.read_bytes()


def check_security_request(env: dict[str, str] | None = None) -> None:
    """Raise IrstError if ROS_SECURITY_ENABLE asks for security the middleware lacks."""
    env = os.environ if env is None else env
    if env.get('ROS_SECURITY_ENABLE', '').lower() != 'true':
        return
    library = fastdds_library()
    if not dds_security_available(library):
        raise IrstError(
            f'ROS_SECURITY_ENABLE=true, but the Fast DDS here ({library or "not found"}) was '
            f'built without the DDS security plugins, so SROS2 enclaves cannot be enforced; '
            f'unset ROS_SECURITY_ENABLE, or run on a ROS 2 install with security (README, '
            f'"Isolation and security")')
