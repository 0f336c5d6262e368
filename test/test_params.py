"""Gimbal parameter validation: every impossible value is refused with its name."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, strategies as st

from irst_ros.core.params import GimbalParams
from irst_ros.errors import ParameterError

from conftest import default_gimbal


def test_defaults_are_valid_and_match_design(gimbal):
    # DESIGN §2: In2 = 0.8, In3 = 2.75, D = -0.25.
    assert gimbal.pitch_inertia == pytest.approx(0.8)
    assert gimbal.azimuth_inertia == pytest.approx(2.75)
    assert gimbal.inertia_difference == pytest.approx(-0.25)


@pytest.mark.parametrize('name, value, match', [
    ('I3A', -1.0, 'gimbal.I3A .* must be positive'),
    ('I1B', 0.0, 'gimbal.I1B .* must be positive'),
    ('c2', -0.1, r'gimbal.c2 = -0.1 .* outside'),
    ('k3', math.nan, 'gimbal.k3 must be finite'),
    ('I2C', math.inf, 'gimbal.I2C must be finite'),
    ('I1C', 0.7, 'gimbal.I1C = 0.7 .* exceeds the sum of the other two moments of body C'),
    ('I2B', 0.9, 'gimbal.I2B = 0.9 .* body B'),
    ('k2', 1e9, 'outside'),
    ('c1', 'fast', 'must be a number'),
    ('c1', True, 'must be a number'),
])
def test_impossible_values_are_refused_by_name(gimbal, name, value, match):
    with pytest.raises(ParameterError, match=match):
        gimbal.with_values(**{name: value})


def test_thin_rod_on_the_triangle_bound_is_admissible(gimbal):
    gimbal.with_values(I1C=0.6, I2C=0.3, I3C=0.3)


def test_from_mapping_names_unknown_and_missing_keys(gimbal):
    values = {f'gimbal.{k}': v for k, v in gimbal.as_dict().items()}
    assert GimbalParams.from_mapping(values) == gimbal
    with pytest.raises(ParameterError, match='unknown gimbal parameter.*gimbal.I4A'):
        GimbalParams.from_mapping({**values, 'gimbal.I4A': 1.0})
    del values['gimbal.k3']
    with pytest.raises(ParameterError, match='missing gimbal parameter.*gimbal.k3'):
        GimbalParams.from_mapping(values)


moments = st.floats(min_value=1e-3, max_value=10.0)


@pytest.mark.slow
@given(a=moments, b=moments, c=moments)
def test_triangle_inequality_decides_admissibility(a, b, c):
    gimbal = default_gimbal()
    admissible = a <= (b + c) * (1 + 1e-12) and b <= (a + c) * (1 + 1e-12) \
        and c <= (a + b) * (1 + 1e-12)
    if admissible:
        assert gimbal.with_values(I1B=a, I2B=b, I3B=c).I1B == a
    else:
        with pytest.raises(ParameterError, match='no rigid body'):
            gimbal.with_values(I1B=a, I2B=b, I3B=c)


@given(value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=3),
                       st.none()))
@pytest.mark.slow
def test_any_value_is_accepted_or_refused_cleanly(value):
    gimbal = default_gimbal()
    try:
        p = gimbal.with_values(c3=value)
    except ParameterError as exc:
        assert 'gimbal.c3' in str(exc)
    else:
        assert math.isfinite(p.c3) and p.c3 >= 0.0
