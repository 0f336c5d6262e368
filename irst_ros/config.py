"""ROS 2 parameter files: finding, reading and merging them as rcl does.

A parameter file maps node names (fully qualified, with ``*`` matching one name
token and ``**`` any number) to ``ros__parameters``; nested keys flatten with dots
(``gimbal: {I3A: 2.0}`` is ``gimbal.I3A``). As in rcl, every ``/**`` section ranks
below every node-specific one (a wildcard pattern like ``/**/plant`` or an exact
name); within each rank, later sections and later files win. Command-line ``-p``
values land in ``/**``, so they lose to a node-specific file section: tools pass
overrides as a generated file instead (:func:`write_overrides`).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, Iterable, MutableMapping

from irst_ros import yaml_io
from irst_ros.errors import ConfigError

PACKAGE = 'irst_ros'
DEFAULTS_FILE = 'gimbal.yaml'


DDS_PROFILES_FILE = 'fastdds.xml'
"""The stack's Fast DDS defaults (in the config directory): see the file."""

DDS_PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
"""The variable Fast DDS 2.x reads its default XML profiles from."""


def dds_environment() -> dict[str, str]:
    """``{DDS_PROFILES_VARIABLE: path}`` of the stack's Fast DDS defaults, or {} where the
    config directory cannot be found (the defaults of Fast DDS then apply)."""
    try:
        return {DDS_PROFILES_VARIABLE: str(config_dir() / DDS_PROFILES_FILE)}
    except ConfigError:
        return {}


def use_dds_defaults(environ: MutableMapping[str, str] = os.environ) -> None:
    """Give ``environ`` (this process's, by default) the stack's Fast DDS defaults unless
    it names a profiles file of its own. Every process that takes part in a stack calls
    it before rclpy loads the middleware: the nodes, the ``irst`` command (its runner
    reads joint_states, and the plant waits for it) and the tests' own process."""
    for var, value in dds_environment().items():
        environ.setdefault(var, value)


def config_dir() -> Path:
    """Return the directory of the package's parameter files.

    The source tree's ``config/`` when running from a checkout, else the installed
    ``share/irst_ros/config`` found through the ament index.
    """
    source = Path(__file__).resolve().parent.parent / 'config'
    if (source / DEFAULTS_FILE).is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory(PACKAGE)) / 'config'
    except Exception as exc:  # PackageNotFoundError, or no ament index at all
        raise ConfigError(
            f'cannot find the {PACKAGE} config directory ({exc}); run from a checkout or '
            f'source the install (AMENT_PREFIX_PATH)') from None
    if not (share / DEFAULTS_FILE).is_file():
        raise ConfigError(f'{share / DEFAULTS_FILE} is missing; reinstall {PACKAGE}')
    return share


def defaults_file() -> Path:
    """Return the path of the shared defaults, ``config/gimbal.yaml``."""
    return config_dir() / DEFAULTS_FILE


def _flatten(prefix: str, tree: Any, out: dict[str, Any], where: str) -> None:
    if isinstance(tree, dict):
        for key, value in tree.items():
            if not isinstance(key, str):
                raise ConfigError(f'{where}: parameter name {key!r} is not a string')
            _flatten(f'{prefix}.{key}' if prefix else key, value, out, where)
    else:
        out[prefix] = tree


def read_parameter_file(path: str | Path) -> list[tuple[str, dict[str, Any]]]:
    """Return ``[(node_pattern, {name: value})]`` in file order.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not YAML, or is not a ROS 2 parameter file.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f'cannot read parameter file {path}: {exc.strerror}') from None
    try:
        doc = yaml_io.load(text, unique_keys=True)
    except yaml_io.YAMLError as exc:
        raise ConfigError(f'{path} is not valid YAML: {exc}') from None
    if not isinstance(doc, dict):
        raise ConfigError(f'{path} is not a ROS 2 parameter file (expected a mapping of '
                          f'node names to ros__parameters)')
    sections = []
    for node, body in doc.items():
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ConfigError(f'{path}: section {node!r} has no ros__parameters')
        values: dict[str, Any] = {}
        _flatten('', body['ros__parameters'] or {}, values, f'{path} [{node}]')
        sections.append((str(node), values))
    return sections


def node_pattern_matches(pattern: str, fqn: str) -> bool:
    """Tell whether an rcl node-name pattern (``/**``, ``/irst/*``) matches ``fqn``."""
    if not pattern.startswith('/'):
        pattern = '/' + pattern
    regex = ''
    for token in re.split(r'(\*\*|\*)', pattern):
        if token == '**':
            regex += '.*'
        elif token == '*':
            regex += '[^/]*'
        else:
            regex += re.escape(token)
    return re.fullmatch(regex.replace('/.*/', '(/.*)?/'), fqn) is not None


def parameters_for(files: Iterable[str | Path], fqn: str) -> dict[str, Any]:
    """Return the merged parameters the node ``fqn`` (e.g. ``/irst/plant``) gets."""
    general: dict[str, Any] = {}
    specific: dict[str, Any] = {}
    for path in files:
        for pattern, values in read_parameter_file(path):
            if pattern == '/**':
                general.update(values)
            elif node_pattern_matches(pattern, fqn):
                specific.update(values)
    return {**general, **specific}


def write_overrides(path: str | Path, fqn: str, values: dict[str, Any]) -> Path:
    """Write ``values`` as a parameter file section for exactly node ``fqn``; return path."""
    def normal(value: Any) -> Any:
        # rcl refuses sequences that mix integers and floats.
        if isinstance(value, (list, tuple)) and any(isinstance(v, float) for v in value):
            return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                    for v in value]
        return list(value) if isinstance(value, tuple) else value
    path = Path(path)
    body = {k: normal(v) for k, v in values.items()}
    path.write_text(yaml_io.dump({fqn: {'ros__parameters': body}},
                                 default_flow_style=None, sort_keys=False))
    return path
