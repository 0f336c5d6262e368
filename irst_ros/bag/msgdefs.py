"""Complete ``ros2msg`` message definitions, as rosbag2 stores them in MCAP schemas.

The top-level ``.msg`` text comes first; every type it uses (recursively) follows,
each after a line of 80 ``=`` and a line ``MSG: pkg/msg/Type``. Definitions are read
from the installed ``share/<pkg>/msg/<Type>.msg`` files (found via the ament index).
"""

from __future__ import annotations

import re
import sys
from functools import lru_cache
from pathlib import Path

from irst_ros.bag.errors import BagError

SEPARATOR = '=' * 80
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def _share(package: str) -> Path:
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(package))
    except Exception:
        # The PyPI wheels install into the interpreter's prefix.
        fallback = Path(sys.prefix) / 'share' / package
        if fallback.is_dir():
            return fallback
        raise BagError(f'message package {package!r} is not installed (set AMENT_PREFIX_PATH '
                       f'to the ROS prefix)') from None


def _split(name: str) -> tuple[str, str]:
    parts = name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'not a message type name: {name!r} (expected pkg/msg/Type)')


@lru_cache(maxsize=None)
def msg_text(msgtype: str) -> str:
    """Return the ``.msg`` text of ``pkg/msg/Type``."""
    package, name = _split(msgtype)
    path = _share(package) / 'msg' / f'{name}.msg'
    if not path.is_file():
        raise BagError(f'no definition for {msgtype} at {path}')
    return path.read_text()


def _dependencies(msgtype: str, text: str) -> list[str]:
    package, _ = _split(msgtype)
    deps = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line or '=' in line.split()[0]:
            continue
        field_type = re.sub(r'\[.*\]$', '', line.split()[0])
        field_type = re.sub(r'<=\d+$', '', field_type)
        if field_type in PRIMITIVES or field_type.startswith('string<='):
            continue
        if field_type == 'Header':
            deps.append('std_msgs/msg/Header')
        elif '/' in field_type:
            pkg, name = _split(field_type)
            deps.append(f'{pkg}/msg/{name}')
        else:
            deps.append(f'{package}/msg/{field_type}')
    return deps


@lru_cache(maxsize=None)
def full_definition(msgtype: str) -> str:
    """Return the complete ``ros2msg`` definition of ``pkg/msg/Type`` with its dependencies."""
    package, name = _split(msgtype)
    top = f'{package}/msg/{name}'
    text = msg_text(top)
    seen: list[str] = []
    queue = _dependencies(top, text)
    while queue:
        dep = queue.pop(0)
        if dep in seen or dep == top:
            continue
        seen.append(dep)
        queue.extend(_dependencies(dep, msg_text(dep)))
    parts = [text.rstrip('\n')]
    for dep in seen:
        parts.append(f'{SEPARATOR}\nMSG: {dep}\n{msg_text(dep).rstrip(chr(10))}')
    return '\n'.join(parts) + '\n'
