"""Message definitions and type hashes, exactly as rosbag2 (Jazzy) stores them.

``full_definition`` follows rosbag2_cpp's ``LocalMessageDefinitionSource``: the
root type's ``.msg`` file as it is installed (comments included), then, for each
type it uses (found with rosbag2's own field-type pattern, in sorted order, depth
first, each once), a newline, a line of 80 ``=``, ``MSG: <type as written in the
file>`` and that type's text. ``type_hash`` is the type's RIHS01 hash, read from the
``<Type>.json`` type description that rosidl installs beside the ``.msg``.

A few interfaces the stack writes have no wheel on PyPI (tf2_msgs): their ``.msg`` text
is in :data:`UNINSTALLED`, and their hash is computed as rosidl computes it
(:func:`rihs01`) from that text's fields and the installed descriptions of the types
they use.
"""

from __future__ import annotations

import copy
import hashlib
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

NESTED_TYPE = 1
"""type_description_interfaces/FieldType: a nested message type ..."""
UNBOUNDED_SEQUENCE = 144
"""... and the offset of an unbounded sequence of a type (``T[]``)."""

UNINSTALLED: dict[str, tuple[str, tuple[tuple[str, int, str], ...]]] = {
    'tf2_msgs/msg/TFMessage': (
        'geometry_msgs/TransformStamped[] transforms\n',
        (('transforms', NESTED_TYPE + UNBOUNDED_SEQUENCE, 'geometry_msgs/msg/TransformStamped'),)),
}
"""``pkg/msg/Type``: (its ``.msg`` text, its fields as (name, type id, nested type)) of
the interfaces the stack writes that no PyPI wheel installs."""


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
    if f'{package}/msg/{name}' in UNINSTALLED:
        return UNINSTALLED[f'{package}/msg/{name}'][0]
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


def rihs01(description: dict) -> str:
    """The RIHS01 hash of a type description (a ``type_description_msg`` as rosidl
    writes it in ``<Type>.json``): SHA-256 of its JSON without default values."""
    hashable = copy.deepcopy(description)
    for td in (hashable['type_description'], *hashable['referenced_type_descriptions']):
        for f in td['fields']:
            f.pop('default_value', None)
    text = json.dumps(hashable, ensure_ascii=True, allow_nan=False, separators=(', ', ': '))
    return 'RIHS01_' + hashlib.sha256(text.encode('utf-8')).hexdigest()


def _installed_description(full: str) -> dict:
    package, name = _split(full)
    path = _share(package) / 'msg' / f'{name}.json'
    try:
        return json.loads(path.read_text())['type_description_msg']
    except (OSError, ValueError, KeyError) as exc:
        raise BagError(f'no type description for {full} in {path} ({exc})') from None


def _uninstalled_description(full: str) -> dict:
    fields, referenced = [], {}
    for field_name, type_id, nested in UNINSTALLED[full][1]:
        fields.append({'name': field_name, 'type': {
            'type_id': type_id, 'capacity': 0, 'string_capacity': 0,
            'nested_type_name': nested}, 'default_value': ''})
        if nested:
            used = _installed_description(nested)
            referenced[nested] = used['type_description']
            referenced.update({t['type_name']: t for t in used['referenced_type_descriptions']})
    return {'type_description': {'type_name': full, 'fields': fields},
            'referenced_type_descriptions': [referenced[k] for k in sorted(referenced)]}


@lru_cache(maxsize=None)
def type_hash(msgtype: str) -> str:
    """Return the RIHS01 type description hash of ``pkg/msg/Type``."""
    package, name = _split(msgtype)
    full = f'{package}/msg/{name}'
    if full in UNINSTALLED:
        return rihs01(_uninstalled_description(full))
    path = _share(package) / 'msg' / f'{name}.json'
    try:
        hashes = json.loads(path.read_text())['type_hashes']
        return next(h['hash_string'] for h in hashes if h['type_name'] == full)
    except (OSError, ValueError, KeyError, TypeError, StopIteration):
        raise BagError(f'no type hash for {full} in {path}') from None
