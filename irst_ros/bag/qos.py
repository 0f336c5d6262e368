"""Offered QoS profiles as rosbag2 (Jazzy, metadata version 9) stores them.

A profile is a mapping with rosbag2's keys: ``history``, ``depth``, ``reliability``,
``durability``, ``deadline``, ``lifespan``, ``liveliness``,
``liveliness_lease_duration`` (each duration ``{sec, nsec}``) and
``avoid_ros_namespace_conventions``; policies are rmw's lower-case names
(``keep_last``, ``reliable``, ``transient_local``, ``automatic``, ...). In
``metadata.yaml`` (and the MCAP ``rosbag2`` metadata record) a topic's profiles are a
YAML sequence of such mappings; in an MCAP channel's metadata they are that sequence
dumped to one YAML string. Bags of metadata version 8 and older, and this project's
own bags before rosbag2-exact writing, hold a string, with integer policies before
version 9: :func:`parse_profiles` reads all of them.
"""

from __future__ import annotations

from typing import Any


from irst_ros import yaml_io
from irst_ros.bag.errors import BagError

KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
        'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
POLICIES = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available'),
    'liveliness': ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic',
                   'unknown', 'best_available'),
}
"""rmw's policy names, in the order of rmw's enum values (metadata <= 8 stores the index)."""

INFINITE_NS = 0x7FFFFFFFFFFFFFFF
"""RMW_DURATION_INFINITE."""


def duration(ns: int) -> dict[str, int]:
    """Return ``{sec, nsec}`` for a duration of ``ns`` nanoseconds."""
    return {'sec': int(ns) // 10**9, 'nsec': int(ns) % 10**9}


def profiles_yaml(profiles: list[dict[str, Any]]) -> str:
    """Return ``profiles`` as the YAML string of an MCAP channel's ``offered_qos_profiles``."""
    return yaml_io.dump(list(profiles), sort_keys=False)  # [] as '[]', as yaml-cpp dumps it


def _policy(key: str, value: Any) -> str:
    names = POLICIES[key]
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(names):
        return names[value]
    if isinstance(value, str) and value.lower() in names:
        return value.lower()
    raise BagError(f'offered_qos_profiles: {key} {value!r} is not an rmw {key} policy')


def parse_profiles(value: Any) -> list[dict[str, Any]]:
    """Return the profiles of a topic from ``metadata.yaml`` or a channel's metadata.

    Accepts a sequence of mappings (version 9) or a YAML string of one (version 8 and
    older, or MCAP channel metadata), with policies as names or rmw enum integers;
    an empty string is no profiles. Policies come back as names.

    Raises
    ------
    BagError
        For anything else, naming what is wrong.
    """
    if value is None or value == '':
        return []
    if isinstance(value, str):
        try:
            value = yaml_io.load(value)
        except yaml_io.YAMLError as exc:
            raise BagError(f'offered_qos_profiles is not YAML: {exc}') from None
        if value is None:
            return []
    if not isinstance(value, list) or not all(isinstance(p, dict) for p in value):
        raise BagError(f'offered_qos_profiles must be a sequence of QoS mappings, '
                       f'got {type(value).__name__}')
    out = []
    for profile in value:
        missing = [k for k in KEYS if k not in profile]
        if missing:
            raise BagError(f'offered_qos_profiles: a profile lacks {", ".join(missing)}')
        parsed = dict(profile)
        for key in POLICIES:
            parsed[key] = _policy(key, profile[key])
        for key in DURATIONS:
            d = profile[key]
            if not (isinstance(d, dict) and isinstance(d.get('sec'), int)
                    and isinstance(d.get('nsec'), int)):
                raise BagError(f'offered_qos_profiles: {key} must be {{sec, nsec}}, got {d!r}')
        out.append(parsed)
    return out


def profile(*, history: str = 'keep_last', depth: int = 10, reliability: str = 'reliable',
            durability: str = 'volatile', liveliness: str = 'automatic') -> dict[str, Any]:
    """Return one complete profile, durations infinite (rmw's defaults as discovered)."""
    infinite = duration(INFINITE_NS)
    return {'history': history, 'depth': depth, 'reliability': reliability,
            'durability': durability, 'deadline': dict(infinite), 'lifespan': dict(infinite),
            'liveliness': liveliness, 'liveliness_lease_duration': dict(infinite),
            'avoid_ros_namespace_conventions': False}
