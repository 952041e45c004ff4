"""The jerk-limited S-curve: rest to rest, exact distance, within v, a and jerk limits."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cdpr_core import InputError, Mission, SCurve, plan_mission, s_curve, trapezoid
from cdpr_core.jerk_limited import s_curves

from ..conftest import MISSIONS

distances = st.floats(0.01, 5000)
speeds = st.floats(1, 2000)
accels = st.floats(1, 20_000)
jerks = st.floats(1, 1_000_000)

PAPER_LENGTHS_MM = np.hypot(
    np.diff([200.0, 1800, 400, 1000, 200, 200]), np.diff([1300.0, 1250, 1150, 700, 700, 1300])
)


def _sampled(profile: SCurve, n: int = 20_001) -> tuple[np.ndarray, ...]:
    t = np.linspace(0.0, profile.duration_s, n)
    return (t, *profile.evaluate(t))


@given(distances, speeds, accels, jerks)
def test_rest_to_rest_exact_distance_within_every_limit(d, v_max, a_max, j_max) -> None:
    profile = s_curve(d, v_max, a_max, j_max)
    t, s, v, a = _sampled(profile)
    dt = t[1] - t[0]
    assert s[0] == 0.0 and v[0] == 0.0 and a[0] == 0.0
    assert s[-1] == d and v[-1] == 0.0 and a[-1] == 0.0
    assert (v >= -1e-12 * v_max).all() and v.max() <= v_max * (1 + 1e-9)
    assert np.abs(a).max() <= a_max * (1 + 1e-9)
    assert (np.diff(s) >= -1e-9 * d).all()
    # Continuous acceleration with |jerk| <= j_max: no step bigger than j_max dt.
    assert np.abs(np.diff(a)).max() <= j_max * dt * (1 + 1e-6) + 1e-9 * a_max
    # s, v, a agree with each other (trapezoidal integration of a and v).
    assert np.allclose(np.diff(v), 0.5 * (a[1:] + a[:-1]) * dt, atol=j_max * dt**2 + 1e-9 * v_max)
    assert np.allclose(np.diff(s), 0.5 * (v[1:] + v[:-1]) * dt, atol=a_max * dt**2 + 1e-9 * d)


@given(distances, speeds, accels, jerks)
def test_duration_is_the_closed_form_optimum(d, v_max, a_max, j_max) -> None:
    profile = s_curve(d, v_max, a_max, j_max)
    a_peak = min(a_max, np.sqrt(v_max * j_max))
    if d >= v_max * (a_peak / j_max + v_max / a_peak):  # v_max is reached
        expected = d / v_max + a_peak / j_max + v_max / a_peak
        assert profile.peak_speed_mm_s == pytest.approx(v_max)
    elif d >= 2 * a_max**3 / j_max**2:  # a_max is reached, v_max is not
        tj = a_max / j_max
        expected = tj + np.sqrt(tj**2 + 4 * d / a_max)
        assert profile.peak_accel_mm_s2 == pytest.approx(a_max)
    else:  # neither
        expected = 4 * np.cbrt(d / (2 * j_max))
    assert profile.duration_s == pytest.approx(expected, rel=1e-9)
    # A jerk limit only slows the trapezoid down.
    assert profile.duration_s >= trapezoid(d, v_max, a_max).duration_s * (1 - 1e-9)


def test_high_jerk_tends_to_the_trapezoid() -> None:
    for d in (10.0, 600.0, 1600.0):
        profile = s_curve(d, 200.0, 133.33, 1e9)
        assert profile.duration_s == pytest.approx(trapezoid(d, 200.0, 133.33).duration_s, rel=1e-5)


def test_the_three_cases_have_their_phases() -> None:
    full = s_curve(1600.0, 200.0, 133.33, 500.0)
    no_cruise = s_curve(300.0, 200.0, 133.33, 500.0)
    no_flat = s_curve(10.0, 200.0, 133.33, 500.0)
    assert full.cruise_time_s > 0 and full.accel_time_s > 2 * full.jerk_time_s
    assert no_cruise.cruise_time_s == 0 and no_cruise.peak_accel_mm_s2 == pytest.approx(133.33)
    assert no_cruise.peak_speed_mm_s < 200.0
    assert no_flat.cruise_time_s == 0 and no_flat.accel_time_s == pytest.approx(
        2 * no_flat.jerk_time_s
    )
    assert no_flat.peak_accel_mm_s2 < 133.33
    assert len(full.limited_by) == 7 and len(no_cruise.limited_by) == 6
    assert [w.split(" from ")[0] for w in no_flat.limited_by] == ["limited by j_max"] * 4


def test_paper_mission_takes_the_closed_form_time() -> None:
    v, a, j = 200.0, 133.33, 500.0
    profiles = s_curves(PAPER_LENGTHS_MM, v, a, j)
    # Every paper segment reaches v_max: T = D / v + a / j + v / a each.
    expected = float(np.sum(PAPER_LENGTHS_MM / v + a / j + v / a))
    assert sum(p.duration_s for p in profiles) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(34.61, abs=0.005)
    data = json.loads((MISSIONS / "paper_example.json").read_text())
    data["profile"] = {"kind": "s_curve", "v_max_mm_s": v, "a_max_mm_s2": a, "j_max_mm_s3": j}
    plan = plan_mission(Mission.model_validate(data))
    # Stretched to whole 1 ms cycles: at most one cycle longer per segment.
    assert expected <= plan.duration_s <= expected + 5e-3
    jerk = np.diff(plan.accel_mm_s2, axis=0) * plan.control_rate_hz
    assert np.hypot(*jerk.T).max() <= j * (1 + 1e-6)
    assert plan.segments[0].limited_by[3].startswith("limited by v_max from 1.77 to")


def test_holds_at_rest_outside_its_span() -> None:
    profile = s_curve(100.0, 50.0, 100.0, 1000.0)
    s, v, a = profile.evaluate(np.array([[-1.0], [profile.duration_s + 1.0]]))
    assert s.shape == (2, 1)
    assert s.ravel().tolist() == [0.0, 100.0]
    assert v.ravel().tolist() == [0.0, 0.0] and a.ravel().tolist() == [0.0, 0.0]


def test_bad_limits_name_the_field() -> None:
    with pytest.raises(InputError, match="j_max_mm_s3: must be a positive finite number"):
        s_curve(100.0, 50.0, 100.0, 0.0)
    with pytest.raises(InputError, match="v_max_mm_s"):
        s_curve(100.0, float("nan"), 100.0, 10.0)
    with pytest.raises(InputError, match="distance_mm: must be positive"):
        s_curve(0.0, 50.0, 100.0, 10.0)
