"""Message definitions and type hashes, exactly as rosbag2 (Jazzy) stores them.

``full_definition`` follows rosbag2_cpp's ``LocalMessageDefinitionSource``: the
root type's ``.msg`` file as it is installed (comments included), then, for each
type it uses (found with rosbag2's own field-type pattern, in sorted order, depth
first, each once), a newline, a line of 80 ``=``, ``MSG: <type as written in the
file>`` and that type's text. ``type_hash`` is the type's RIHS01 hash, read from the
``<Type>.json`` type description that rosidl installs beside the ``.msg``.
"""

from __future__ import annotations

import json
import re
import sys
from functools import lru_cache
from pathlib import Path

from irst_ros.bag.errors import BagError

SEPARATOR = '=' * 80
PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                        'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'})
# rosbag2_cpp's PACKAGE_TYPENAME_REGEX and MSG_FIELD_TYPE_REGEX.
_TYPENAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$')
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_MAX_DEPTH = 50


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


def _split(msgtype: str) -> tuple[str, str]:
    match = _TYPENAME.match(msgtype)
    if match is None:
        raise BagError(f'not a message type name: {msgtype!r} (expected pkg/msg/Type)')
    return match.group(1), match.group(2)


@lru_cache(maxsize=None)
def msg_text(msgtype: str) -> str:
    """Return the installed ``.msg`` text of ``pkg/msg/Type`` (or ``pkg/Type``)."""
    package, name = _split(msgtype)
    path = _share(package) / 'msg' / f'{name}.msg'
    if not path.is_file():
        raise BagError(f'no definition for {msgtype} at {path}')
    return path.read_text()


def dependencies(text: str, package: str) -> list[str]:
    """Return the types a ``.msg`` text uses, as rosbag2 finds them (sorted, unique)."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVES:
            continue
        found.add(name if '/' in name else f'{package}/{name}')
    return sorted(found)


@lru_cache(maxsize=None)
def full_definition(msgtype: str) -> str:
    """Return the ``ros2msg`` schema text rosbag2 writes for ``pkg/msg/Type``."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f'reached the recursion limit resolving {msgtype}')
        text = msg_text(name)
        out = text
        for dep in dependencies(text, _split(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out += f'\n{SEPARATOR}\nMSG: {dep}\n' + append(dep, depth - 1)
        return out
    return append(msgtype, _MAX_DEPTH)


@lru_cache(maxsize=None)
def type_hash(msgtype: str) -> str:
    """Return the RIHS01 type description hash of ``pkg/msg/Type``."""
    package, name = _split(msgtype)
    path = _share(package) / 'msg' / f'{name}.json'
    full = f'{package}/msg/{name}'
    try:
        hashes = json.loads(path.read_text())['type_hashes']
        return next(h['hash_string'] for h in hashes if h['type_name'] == full)
    except (OSError, ValueError, KeyError, TypeError, StopIteration):
        raise BagError(f'no type hash for {full} in {path}') from None
