"""Plan.at_time: a plan read at any time, like ruckig's trajectory.at_time.

At the sample times it gives the samples exactly; between two samples it interpolates
linearly between them; outside the plan it holds the first or last sample.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cdpr_core import Mission, Plan, RobotConfig, plan_mission
from tests.conftest import MISSIONS

COLUMNS = ("position_mm", "velocity_mm_s", "accel_mm_s2", "cable_length_mm", "tension_n")
KINDS = {
    "equal_thirds": {"kind": "equal_thirds", "v_max_mm_s": 200, "a_max_mm_s2": 200},
    "s_curve": {"kind": "s_curve", "v_max_mm_s": 200, "a_max_mm_s2": 133.33, "j_max_mm_s3": 500},
}


@cache
def _plan(kind: str) -> Plan:
    """The paper's loop with a dwell on every other stop (held samples between the moves)."""
    raw = Mission.load(MISSIONS / "paper_example.json").model_dump(exclude_none=True)
    raw["waypoints"] = [dict(w, dwell_s=0.25 * (i % 2)) for i, w in enumerate(raw["waypoints"])]
    raw["profile"] = KINDS[kind]
    robot = RobotConfig.load(MISSIONS / "robot.json")
    return plan_mission(Mission.model_validate(raw), robot)


kinds = st.sampled_from(sorted(KINDS))


@given(kinds, st.lists(st.integers(0, 10**9), min_size=1, max_size=20))
def test_at_the_sample_times_it_gives_the_samples_exactly(kind: str, picks: list[int]) -> None:
    plan = _plan(kind)
    k = np.array(picks) % plan.t_s.size
    state = plan.at_time(plan.t_s[k])
    np.testing.assert_array_equal(state.t_s, plan.t_s[k])
    for name in COLUMNS:
        np.testing.assert_array_equal(getattr(state, name), getattr(plan, name)[k])
    np.testing.assert_array_equal(state.segment_index, plan.segment_index[k])


def test_the_whole_time_axis_at_once_is_the_plan() -> None:
    plan = _plan("equal_thirds")
    state = plan.at_time(plan.t_s)
    for name in COLUMNS:
        np.testing.assert_array_equal(getattr(state, name), getattr(plan, name))


@given(kinds, st.integers(0, 10**9), st.floats(0.0, 1.0, exclude_max=True))
def test_between_two_samples_it_interpolates_linearly(kind: str, pick: int, f: float) -> None:
    plan = _plan(kind)
    k = pick % (plan.t_s.size - 1)
    t = plan.t_s[k] + f * (plan.t_s[k + 1] - plan.t_s[k])
    state = plan.at_time(t)
    for name in COLUMNS:
        before, after = getattr(plan, name)[k], getattr(plan, name)[k + 1]
        got = getattr(state, name)
        np.testing.assert_allclose(got, before + f * (after - before), rtol=1e-9, atol=1e-9)
        low, high = np.minimum(before, after), np.maximum(before, after)
        assert np.all((got >= low - 1e-9) & (got <= high + 1e-9))
    assert state.position_mm.shape == (2,) and state.cable_length_mm.shape == (4,)
    moving = plan.segment_index[k + 1] if f > 0 else plan.segment_index[k]
    assert state.segment_index == moving  # between samples: the move towards the next


def test_outside_the_plan_it_holds_the_ends_and_keeps_the_shape_asked() -> None:
    plan = _plan("equal_thirds")
    state = plan.at_time([[-5.0, np.nan], [plan.duration_s + 1.0, np.inf]])
    assert state.position_mm.shape == (2, 2, 2) and state.cable_length_mm.shape == (2, 2, 4)
    np.testing.assert_array_equal(state.position_mm[0], [plan.position_mm[0]] * 2)
    np.testing.assert_array_equal(state.position_mm[1], [plan.position_mm[-1]] * 2)
    np.testing.assert_array_equal(state.t_s, [[0.0, 0.0], [plan.duration_s] * 2])


def test_a_plan_of_one_sample_is_that_sample_at_every_time(robot: RobotConfig) -> None:
    mission = Mission.model_validate(
        {
            "name": "one",
            "waypoints": [{"x_mm": 1000, "y_mm": 800}],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 200},
        }
    )
    plan = plan_mission(mission, robot)
    assert plan.t_s.size == 1
    assert plan.at_time(3.0).position_mm.tolist() == pytest.approx([1000.0, 800.0])
