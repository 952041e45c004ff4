"""The planner: the paper's example, the setpoint buffer, dwell, duplicates, violations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cdpr_core import (
    Mission,
    PlanningError,
    RobotConfig,
    cable_lengths_mm,
    driven_tensions_n,
    plan_mission,
)

ROBOT = RobotConfig()
PAPER_POINTS = [(200, 1300), (1800, 1250), (400, 1150), (1000, 700), (200, 700), (200, 1300)]


def _mission(points, kind="trapezoid", v=200.0, a=400.0, rate=1000.0, dwell=None, **kw) -> Mission:
    dwell = dwell or [0.0] * len(points)
    return Mission.model_validate(
        {
            "name": "test",
            "waypoints": [
                {"x_mm": float(x), "y_mm": float(y), "dwell_s": d}
                for (x, y), d in zip(points, dwell, strict=True)
            ],
            "profile": {"kind": kind, "v_max_mm_s": v, "a_max_mm_s2": a},
            "control_rate_hz": rate,
            **kw,
        }
    )


def test_paper_example_duration_follows_from_the_formulas(paper_mission, robot) -> None:
    plan = plan_mission(paper_mission, robot)
    lengths = np.hypot(*np.diff(np.array(PAPER_POINTS, dtype=float), axis=0).T)
    # Equal thirds: T = 3 D / (2 v_max) per segment, each rounded up to whole 1 ms cycles.
    expected = np.ceil(1.5 * lengths / 200.0 * 1000 - 1e-9).sum() / 1000
    assert plan.duration_s == pytest.approx(expected, abs=1e-12)
    assert plan.duration_s == pytest.approx(38.658, abs=1e-3)  # the paper reports 39.1 s
    assert 1.5 * lengths.sum() / 200 == pytest.approx(38.6576, abs=1e-4)  # before rounding
    assert len(plan.segments) == 5 and plan.feasible


def test_plan_arrays_have_one_row_per_cycle(paper_mission) -> None:
    plan = plan_mission(paper_mission)
    n = plan.t_s.size
    assert n == 38659
    for name, width in [
        ("position_mm", 2),
        ("velocity_mm_s", 2),
        ("accel_mm_s2", 2),
        ("cable_length_mm", 4),
        ("cable_speed_mm_s", 4),
        ("cable_accel_mm_s2", 4),
        ("tension_n", 2),
    ]:
        assert getattr(plan, name).shape == (n, width), name
    np.testing.assert_allclose(np.diff(plan.t_s), 1e-3)
    assert plan.setpoints_mm.shape == (n, 2)


def test_plan_arrays_agree_with_the_public_functions(paper_mission) -> None:
    plan = plan_mission(paper_mission)
    np.testing.assert_allclose(plan.cable_length_mm, cable_lengths_mm(plan.robot, plan.position_mm))
    np.testing.assert_allclose(
        plan.tension_n,
        driven_tensions_n(plan.robot, plan.position_mm, plan.accel_mm_s2),
        rtol=1e-12,
        atol=1e-9,
    )


def test_last_setpoint_of_each_segment_is_its_waypoint_exactly(paper_mission) -> None:
    plan = plan_mission(paper_mission)
    for seg in plan.segments:
        assert tuple(plan.position_mm[seg.last_sample]) == seg.end_mm
        expected = cable_lengths_mm(plan.robot, [seg.end_mm])[0, 1:3]
        np.testing.assert_array_equal(plan.setpoints_mm[seg.last_sample], expected)


points_in_workspace = st.tuples(st.floats(300, 1700), st.floats(400, 1200))


@given(st.lists(points_in_workspace, min_size=2, max_size=6, unique=True))
def test_increments_add_up_to_the_length_change_of_each_segment(points) -> None:
    plan = plan_mission(_mission(points), raise_on_violation=False)
    inc = plan.setpoint_increments_mm
    for seg in plan.segments:
        total = inc[seg.first_sample : seg.last_sample].sum(axis=0)
        change = (
            cable_lengths_mm(ROBOT, [seg.end_mm])[0, 1:3]
            - cable_lengths_mm(ROBOT, [seg.start_mm])[0, 1:3]
        )
        np.testing.assert_allclose(total, change, atol=1e-9)


@given(
    st.lists(points_in_workspace, min_size=2, max_size=5, unique=True),
    st.sampled_from([10.0, 250.0, 1000.0, 4000.0]),
)
def test_segments_last_whole_cycles_and_never_exceed_the_profile_limits(points, rate) -> None:
    plan = plan_mission(_mission(points, v=150.0, a=300.0, rate=rate), raise_on_violation=False)
    for seg in plan.segments:
        cycles = seg.duration_s * rate
        assert cycles == pytest.approx(round(cycles), abs=1e-6)
        assert seg.peak_speed_mm_s <= 150.0 * (1 + 1e-12)
        assert seg.accel_mm_s2 <= 300.0 * (1 + 1e-12)
    speed = np.hypot(*plan.velocity_mm_s.T)
    assert speed.max() <= 150.0 * (1 + 1e-12)
    assert speed[0] == 0 and speed[-1] == 0


def test_dwell_adds_held_samples_at_the_waypoint() -> None:
    points = [(500, 800), (900, 800), (900, 1000)]
    without = plan_mission(_mission(points))
    with_dwell = plan_mission(_mission(points, dwell=[0.5, 2.0, 0.25]))
    assert with_dwell.duration_s == pytest.approx(without.duration_s + 2.75)
    held = with_dwell.waypoint_index == 1
    assert held.sum() == 2001  # the arrival sample plus 2000 held cycles
    np.testing.assert_array_equal(with_dwell.position_mm[held], [[900.0, 800.0]] * 2001)
    assert (with_dwell.velocity_mm_s[held] == 0).all()
    assert with_dwell.departure_sample[1] - with_dwell.arrival_sample[1] == 2000


def test_double_click_is_merged_with_a_warning_keeping_the_dwell() -> None:
    plan = plan_mission(
        _mission([(500, 800), (900, 800), (900, 800), (900, 1000)], dwell=[0, 0, 1.0, 0])
    )
    assert len(plan.waypoints) == 3 and len(plan.segments) == 2
    assert plan.waypoints[1].dwell_s == 1.0
    assert plan.warnings == [
        "waypoint 3 repeats waypoint 2 at (900, 800) mm: merged into one, keeping the longer dwell"
    ]


def test_single_waypoint_mission_is_a_dwell() -> None:
    plan = plan_mission(_mission([(1000, 800)], dwell=[1.0]))
    assert plan.duration_s == pytest.approx(1.0)
    assert plan.segments == [] and (plan.segment_index == -1).all()


def test_plan_id_is_a_content_hash(paper_mission) -> None:
    a = plan_mission(paper_mission, ROBOT)
    b = plan_mission(Mission.model_validate_json(paper_mission.to_json()), RobotConfig())
    assert a.plan_id == b.plan_id
    other_robot = plan_mission(paper_mission, RobotConfig(platform_mass_kg=4.5))
    assert other_robot.plan_id != a.plan_id
    faster = paper_mission.model_copy(
        update={"profile": paper_mission.profile.model_copy(update={"v_max_mm_s": 190.0})}
    )
    assert plan_mission(faster).plan_id != a.plan_id
    # Notes move nothing, so they do not change the id.
    assert plan_mission(paper_mission, RobotConfig(notes="x")).plan_id == a.plan_id


def test_the_summary_is_computed_once_and_each_caller_gets_its_own_copy(paper_mission) -> None:
    plan = plan_mission(paper_mission)
    first = plan.summary()
    first["segments"].clear()  # a caller changes its copy (the API pops the segments)
    first["duration_s"] = -1.0
    again = plan.summary()
    assert again["duration_s"] == plan.duration_s and len(again["segments"]) == len(plan.segments)
    assert again == plan_mission(paper_mission).summary()


def test_infeasible_mission_reports_every_violation_in_words() -> None:
    points = [(1000, 800), (1000, 1460), (50, 700)]  # near the top edge, then outside the margin
    with pytest.raises(PlanningError) as info:
        plan_mission(_mission(points))
    quantities = {v.quantity for v in info.value.violations}
    assert {"edge_margin", "T2_max", "T3_max"} <= quantities
    segments = {v.segment for v in info.value.violations}
    assert segments == {0, 1}
    edge = next(v for v in info.value.violations if v.quantity == "edge_margin")
    assert edge.limit == 100.0 and edge.value < 100.0
    assert edge.t_start_s <= edge.t_s <= edge.t_end_s
    assert "inside the 100 mm margin" in edge.message
    assert info.value.plan is not None and not info.value.plan.feasible
    assert "mission is infeasible" in str(info.value)


def test_winch_limits_are_checked_on_every_sample() -> None:
    slow_winch = RobotConfig(cable_speed_max_mm_s=100.0, cable_accel_max_mm_s2=150.0)
    with pytest.raises(PlanningError) as info:
        plan_mission(_mission([(400, 800), (1600, 800)], v=200.0, a=400.0), slow_winch)
    found = {v.quantity for v in info.value.violations}
    assert {"L2_speed", "L3_speed", "L2_accel", "L3_accel"} <= found
    speed = next(v for v in info.value.violations if v.quantity == "L2_speed")
    assert speed.value > 100.0 and "L2 cable speed reaches" in speed.message
    assert "above the 100 mm/s limit" in speed.message


def test_sensor_speed_is_checked() -> None:
    slow_pots = RobotConfig(sensor_speed_max_mm_s=120.0)
    with pytest.raises(PlanningError, match="L1 sensor cable speed reaches"):
        plan_mission(_mission([(400, 800), (1600, 800)]), slow_pots)


def test_slack_cable_is_found_where_it_happens() -> None:
    light = RobotConfig(platform_mass_kg=1.0, tension_min_n=8.0)
    with pytest.raises(PlanningError) as info:
        plan_mission(_mission([(1000, 800), (250, 400)]), light)
    slack = [v for v in info.value.violations if v.quantity == "T3_min"]
    assert slack and slack[0].value < 8.0
    assert "T3 falls to" in slack[0].message and "below the 8 N minimum" in slack[0].message


def test_equal_thirds_acceleration_is_checked_against_a_max() -> None:
    # 2 v^2 / D = 2 * 200^2 / 300 = 266.7 mm/s^2 > 200
    with pytest.raises(PlanningError) as info:
        plan_mission(_mission([(500, 800), (800, 800)], kind="equal_thirds", v=200.0, a=200.0))
    (violation,) = [v for v in info.value.violations if v.quantity == "profile_accel"]
    assert violation.value == pytest.approx(266.67, abs=0.01) and violation.segment == 0
    assert "lower v_max, raise a_max or use the trapezoid" in violation.message


def test_mission_robot_is_used_and_a_different_robot_warns() -> None:
    own = RobotConfig(frame_width_mm=2400.0)
    mission = _mission([(500, 800), (2100, 800)], robot=own.model_dump())
    assert plan_mission(mission).robot == own
    with pytest.raises(PlanningError, match="100.0 mm outside the frame"):
        plan_mission(mission, RobotConfig())  # 2100 mm is 100 mm outside the default 2000 mm frame
    plan = plan_mission(mission, RobotConfig(frame_width_mm=2500.0))
    assert plan.warnings == [
        "the mission was saved for a different robot; it was planned for the robot in use"
    ]


def test_summary_is_json_friendly(paper_mission) -> None:
    import json

    summary = plan_mission(paper_mission).summary()
    again = json.loads(json.dumps(summary))
    assert again["duration_s"] == pytest.approx(38.658)
    assert again["n_segments"] == 5 and again["feasible"] is True
    assert set(again["peak_cable_speed_mm_s"]) == {"L2", "L3"}
    assert again["lowest_tension_margin_n"] > 0


def test_a_violation_names_the_waypoints_of_its_segment_and_how_far_outside_it_is() -> None:
    mission = Mission.model_validate(
        {
            "name": "test",
            "waypoints": [
                {"x_mm": 400, "y_mm": 900, "label": "tube 12"},
                {"x_mm": 1000, "y_mm": 900},
                {"x_mm": 2500, "y_mm": 1050, "label": "tube 90"},
            ],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
        }
    )
    with pytest.raises(PlanningError) as info:
        plan_mission(mission)
    edge = next(v for v in info.value.violations if v.quantity == "edge_margin")
    assert edge.message.startswith("segment 2, from waypoint 2 to waypoint 3 ('tube 90'): ")
    assert "the platform is 500.0 mm outside the frame" in edge.message
    assert "within -" not in edge.message
    fields = edge.to_dict()
    assert (fields["segment"], fields["from_waypoint"], fields["to_waypoint"]) == (1, 1, 2)
