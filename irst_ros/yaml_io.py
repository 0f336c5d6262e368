"""YAML as the project reads and writes it: PyYAML's safe subset, through libyaml.

PyYAML's pure-Python scanner and emitter are slow enough to show in a node's start-up
(about 30 ms per parameter file, which every node reads three of) and in the recorder's
metadata rewrites; its libyaml classes (``CSafeLoader``, ``CSafeDumper``) parse and emit
the same documents 5-9 times faster, byte for byte the same text on what this project
writes. Where PyYAML was built without libyaml the Python classes stand in.
"""

from __future__ import annotations

from typing import Any

import yaml

YAMLError = yaml.YAMLError

SafeLoader: type = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
"""The safe loader: libyaml's ``CSafeLoader`` when PyYAML has it (not a subclass of
``yaml.SafeLoader``, the same constructor and resolver), else ``yaml.SafeLoader``."""

SafeDumper: type = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
"""The safe dumper (libyaml's when PyYAML has it)."""


class UniqueKeyLoader(SafeLoader):  # type: ignore[misc, valid-type]
    """A safe loader that refuses a repeated key instead of keeping only the last."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'key {key!r} appears twice', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def load(text: str, *, unique_keys: bool = False) -> Any:
    """Parse one YAML document (safe subset); ``unique_keys`` refuses a repeated key."""
    return yaml.load(text, Loader=UniqueKeyLoader if unique_keys else SafeLoader)


def dump(data: Any, **options: Any) -> str:
    """Emit ``data`` as YAML (safe subset), with ``yaml.safe_dump``'s ``options``."""
    return yaml.dump(data, Dumper=SafeDumper, **options)


__all__ = ['SafeDumper', 'SafeLoader', 'UniqueKeyLoader', 'YAMLError', 'dump', 'load']
