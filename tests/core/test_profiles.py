"""Trapezoid and equal-thirds profiles: rest to rest, exact distance, within limits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cdpr_core import InputError, Trapezoid, equal_thirds, trapezoid
from cdpr_core.profiles import TimeScaled

distances = st.floats(0.01, 5000)
speeds = st.floats(1, 2000)
accels = st.floats(1, 20000)


def _sampled(profile: Trapezoid, n: int = 4001) -> tuple[np.ndarray, ...]:
    t = np.linspace(0.0, profile.duration_s, n)
    return (t, *profile.evaluate(t))


@given(distances, speeds, accels)
def test_trapezoid_is_rest_to_rest_and_within_limits(d, v_max, a_max) -> None:
    profile = trapezoid(d, v_max, a_max)
    t, s, v, a = _sampled(profile)
    assert s[0] == 0 and v[0] == 0 and v[-1] == pytest.approx(0, abs=1e-9 * v_max)
    assert s[-1] == pytest.approx(d, rel=1e-12)
    assert (v <= v_max * (1 + 1e-12)).all() and (v >= 0).all()
    assert (np.abs(a) <= a_max * (1 + 1e-12)).all()
    assert (np.diff(s) >= -1e-9).all()
    # Continuous speed: no jump bigger than a_max dt between samples.
    assert np.abs(np.diff(v)).max() <= a_max * (t[1] - t[0]) * (1 + 1e-6)


@given(distances, speeds, accels)
def test_trapezoid_is_time_optimal(d, v_max, a_max) -> None:
    profile = trapezoid(d, v_max, a_max)
    if d >= v_max**2 / a_max:
        assert profile.duration_s == pytest.approx(d / v_max + v_max / a_max)
    else:
        assert profile.duration_s == pytest.approx(2 * np.sqrt(d / a_max))
        assert profile.cruise_mm_s == pytest.approx(np.sqrt(a_max * d))


@given(distances, speeds)
def test_equal_thirds_splits_time_in_three(d, v_max) -> None:
    profile = equal_thirds(d, v_max)
    assert profile.duration_s == pytest.approx(3 * d / (2 * v_max))
    assert profile.accel_time_s == pytest.approx(profile.duration_s / 3)
    assert profile.accel_mm_s2 == pytest.approx(2 * v_max**2 / d)
    t, s, v, _ = _sampled(profile)
    assert s[-1] == pytest.approx(d, rel=1e-12)
    assert v.max() == pytest.approx(v_max, rel=1e-3)


def test_profile_holds_at_rest_outside_its_span() -> None:
    profile = trapezoid(100.0, 50.0, 100.0)
    s, v, a = profile.evaluate(np.array([-1.0, profile.duration_s + 1.0]))
    assert s.tolist() == [0.0, 100.0]
    assert v.tolist() == [0.0, 0.0]
    assert a.tolist() == [0.0, 0.0]


@given(distances, speeds, accels, st.floats(1.0, 3.0))
def test_stretching_only_lowers_speed_and_acceleration(d, v_max, a_max, factor) -> None:
    profile = trapezoid(d, v_max, a_max)
    slow = profile.stretched(profile.duration_s * factor)
    assert slow.duration_s == pytest.approx(profile.duration_s * factor)
    assert slow.cruise_mm_s <= profile.cruise_mm_s and slow.accel_mm_s2 <= profile.accel_mm_s2
    scaled = TimeScaled(profile, profile.duration_s * factor)
    t = np.linspace(0, scaled.duration_s, 101)
    np.testing.assert_allclose(scaled.evaluate(t)[0], slow.evaluate(t)[0], rtol=1e-9, atol=1e-9)


def test_bad_limits_name_the_field() -> None:
    with pytest.raises(InputError, match="v_max_mm_s: must be a positive finite number"):
        trapezoid(100.0, 0.0, 100.0)
    with pytest.raises(InputError, match="distance_mm: must be a positive finite number"):
        equal_thirds(float("nan"), 100.0)
    with pytest.raises(InputError, match="a_max_mm_s2"):
        trapezoid(100.0, 10.0, -1.0)
