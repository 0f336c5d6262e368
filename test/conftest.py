"""Shared fixtures: the default gimbal from config/gimbal.yaml (the one source of truth)."""

from __future__ import annotations

import pytest

from irst_ros.config import defaults_file, parameters_for
from irst_ros.core.params import GimbalParams


def default_values(fqn: str = '/irst/plant') -> dict:
    return parameters_for([defaults_file()], fqn)


def default_gimbal() -> GimbalParams:
    values = default_values()
    return GimbalParams.from_mapping({k: v for k, v in values.items() if k.startswith('gimbal.')})


@pytest.fixture
def gimbal() -> GimbalParams:
    return default_gimbal()


@pytest.fixture
def harness(tmp_path):
    from rosutil import Harness
    h = Harness(tmp_path)
    try:
        yield h
    finally:
        h.close()
