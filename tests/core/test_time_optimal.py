"""The time-optimal profile: fastest within every limit, and says which limit binds when."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from cdpr_core import (
    InputError,
    Mission,
    MissionFileError,
    PlanningError,
    ProfileSpec,
    RobotConfig,
    TimeOptimalProfile,
    driven_tensions_n,
    plan_mission,
    time_optimal,
    time_optimal_profiles,
    trapezoid,
)
from cdpr_core.topp import LIMIT_NAMES

from ..conftest import MISSIONS, ROOT

PAPER_POINTS = [(200, 1300), (1800, 1250), (400, 1150), (1000, 700), (200, 700), (200, 1300)]
# The optimum for the paper's path under these winch limits, from an independent solver
# (and this one at 16000 stations per segment: 32.14154 s).
PAPER_OPTIMUM_S = 32.1415
WIDE = {
    "sensor_speed_max_mm_s": 100_000.0,
    "tension_min_n": 0.0,
    "tension_max_n": 100_000.0,
}


@pytest.fixture
def winch_robot() -> RobotConfig:
    """Winch limits of the comparison (200 mm/s, 133.33 mm/s^2); nothing else binds, and
    plans may use the whole acceleration limit (no servo headroom), as the solver did."""
    return RobotConfig(
        cable_speed_max_mm_s=200.0,
        cable_accel_max_mm_s2=133.33,
        servo_accel_headroom=0.0,
        **WIDE,
    )


def _mission(points, profile, rate: float = 1000.0) -> Mission:
    return Mission(
        name="t",
        waypoints=[{"x_mm": float(x), "y_mm": float(y)} for x, y in points],
        profile=profile,
        control_rate_hz=rate,
    )


def _assert_within_limits(plan, robot: RobotConfig, rel: float = 1e-6) -> None:
    speed, accel, tension = plan.cable_speed_mm_s, plan.cable_accel_mm_s2, plan.tension_n
    assert np.abs(speed[:, 1:3]).max() <= robot.cable_speed_max_mm_s * (1 + rel)
    assert np.abs(accel[:, 1:3]).max() <= robot.cable_accel_max_mm_s2 * (1 + rel)
    assert np.abs(speed[:, [0, 3]]).max() <= robot.sensor_speed_max_mm_s * (1 + rel)
    assert tension.max() <= robot.tension_max_n * (1 + rel)
    assert tension.min() >= robot.tension_min_n * (1 - rel)


def test_paper_mission_is_within_a_thousandth_of_the_optimum(winch_robot) -> None:
    plan = plan_mission(_mission(PAPER_POINTS, {"kind": "time_optimal"}), winch_robot)
    assert plan.duration_s == pytest.approx(PAPER_OPTIMUM_S, rel=1e-3)
    # Never faster than the optimum: that would take breaking a limit.
    assert plan.duration_s >= PAPER_OPTIMUM_S * (1 - 1e-5)
    _assert_within_limits(plan, winch_robot)
    # The winches are used to their limits, not merely kept below them.
    assert np.abs(plan.cable_speed_mm_s[:, 1:3]).max() == pytest.approx(200.0, rel=1e-4)
    assert np.abs(plan.cable_accel_mm_s2[:, 1:3]).max() == pytest.approx(133.33, rel=1e-4)


def test_beats_every_cartesian_profile_under_the_same_limits(winch_robot) -> None:
    limits = {"v_max_mm_s": 200.0, "a_max_mm_s2": 133.33}
    fastest = plan_mission(_mission(PAPER_POINTS, {"kind": "time_optimal"}), winch_robot)
    for profile in (
        {"kind": "equal_thirds", **limits},
        {"kind": "trapezoid", **limits},
        {"kind": "s_curve", **limits, "j_max_mm_s3": 500.0},
    ):
        other = plan_mission(_mission(PAPER_POINTS, profile), winch_robot, raise_on_violation=False)
        assert fastest.duration_s < other.duration_s, profile["kind"]


def test_cartesian_limits_alone_give_the_trapezoid() -> None:
    free = RobotConfig(cable_speed_max_mm_s=100_000.0, cable_accel_max_mm_s2=1_000_000.0, **WIDE)
    for start, end, v_max, a_max in [
        ((200, 1300), (1800, 1250), 200.0, 133.33),
        ((300, 300), (500, 400), 200.0, 1000.0),
        ((1000, 700), (999, 700), 300.0, 200.0),  # a triangle: v_max never reached
    ]:
        profile = time_optimal(free, start, end, v_max_mm_s=v_max, a_max_mm_s2=a_max)
        closed_form = trapezoid(float(np.hypot(*np.subtract(end, start))), v_max, a_max)
        assert profile.duration_s == pytest.approx(closed_form.duration_s, rel=1e-4)
        assert profile.duration_s >= closed_form.duration_s * (1 - 1e-12)


def test_the_plan_says_what_limits_each_part(winch_robot) -> None:
    plan = plan_mission(_mission(PAPER_POINTS, {"kind": "time_optimal"}), winch_robot)
    for seg in plan.segments:
        words = seg.limited_by
        assert words, seg.index
        assert words[0].startswith("limited by ") and " from 0.00 to " in words[0]
        assert words[-1].endswith(f" to {seg.duration_s:.2f} s")
        # From rest, the drives' acceleration binds first and last; speed in between.
        assert "L2 acceleration" in words[0] or "L3 acceleration" in words[0]
        assert "acceleration" in words[-1]
        assert any("speed" in w for w in words[1:-1])
        assert seg.to_dict()["limited_by"] == list(words)
    assert plan.segments[0].limited_by[0].startswith("limited by L3 acceleration from 0.00 to")


def test_binding_tension_is_named_and_kept() -> None:
    heavy = RobotConfig(
        platform_mass_kg=10.0,
        tension_min_n=20.0,
        tension_max_n=150.0,
        cable_speed_max_mm_s=2000.0,
        cable_accel_max_mm_s2=20_000.0,
        sensor_speed_max_mm_s=5000.0,
    )
    plan = plan_mission(_mission([(300, 800), (1700, 800)], {"kind": "time_optimal"}), heavy)
    _assert_within_limits(plan, heavy)
    assert plan.tension_n.max() == pytest.approx(150.0, rel=2e-3)
    words = plan.segments[0].limited_by
    assert "T3 maximum tension" in words[0] and "T2 maximum tension" in words[-1]


def test_stretch_to_whole_cycles_at_the_lowest_rate_still_passes(winch_robot) -> None:
    for rate in (10.0, 37.0, 10_000.0):
        plan = plan_mission(_mission(PAPER_POINTS, {"kind": "time_optimal"}, rate), winch_robot)
        assert plan.feasible
        _assert_within_limits(plan, winch_robot)


def test_a_segment_that_cannot_rest_is_infeasible_in_words() -> None:
    robot = RobotConfig(platform_mass_kg=10.0, tension_min_n=20.0, tension_max_n=150.0)
    points = [(1000, 400), (1000, 1200)]  # T2 = T3 = 184 N at rest at the top point
    profile = time_optimal(robot, *points)
    assert not profile.feasible
    assert profile.limited_by[0].startswith("infeasible: the platform cannot rest")
    with pytest.raises(PlanningError, match="T2 reaches .* above the 150 N limit"):
        plan_mission(_mission(points, {"kind": "time_optimal"}), robot)


@pytest.mark.parametrize(
    ("points", "why"),
    [
        ([(0, 0), (500, 500)], "passes through a cable anchor"),
        ([(1000, 1500), (1000, 800)], "cannot rest at an end"),  # on the top edge
        ([(500, 1400), (1500, 1600)], "cannot rest at an end"),  # across it
        ([(-100, 500), (500, 500)], "cannot rest at an end"),  # outside the frame
    ],
)
def test_impossible_geometry_gives_violations_not_errors(points, why) -> None:
    plan = plan_mission(
        _mission(points, {"kind": "time_optimal"}), RobotConfig(), raise_on_violation=False
    )
    assert np.isfinite(plan.duration_s) and plan.violations
    words = plan.segments[0].limited_by[0]
    assert words.startswith("infeasible: ") and why in words


def test_profile_shape_and_rest_outside_its_span(winch_robot) -> None:
    profile = time_optimal(winch_robot, (400, 1150), (1000, 700))
    assert isinstance(profile, TimeOptimalProfile)
    t = np.linspace(-1.0, profile.duration_s + 1.0, 12).reshape(3, 4)
    s, v, a = profile.evaluate(t)
    assert s.shape == v.shape == a.shape == (3, 4)
    s, v, a = profile.evaluate(np.array([-1.0, 0.0, profile.duration_s, profile.duration_s + 1]))
    assert s.tolist() == [0.0, 0.0, 750.0, 750.0]
    assert v.tolist() == [0.0, 0.0, 0.0, 0.0]
    assert a[0] == 0.0 and a[1] > 0 and a[2:].tolist() == [0.0, 0.0]


def test_many_segments_at_once_equal_one_at_a_time(winch_robot) -> None:
    starts, ends = np.array(PAPER_POINTS[:-1]), np.array(PAPER_POINTS[1:])
    together = time_optimal_profiles(winch_robot, starts, ends)
    alone = [time_optimal(winch_robot, a, b) for a, b in zip(starts, ends, strict=True)]
    for x, y in zip(together, alone, strict=True):
        assert x.duration_s == pytest.approx(y.duration_s, rel=1e-12)


def test_bad_inputs_name_the_field(winch_robot) -> None:
    with pytest.raises(InputError, match="ends_mm: every segment must have a positive length"):
        time_optimal(winch_robot, (500, 500), (500, 500))
    with pytest.raises(InputError, match="stations: must be at least 2"):
        time_optimal(winch_robot, (500, 500), (600, 500), stations=1)
    with pytest.raises(InputError, match="v_max_mm_s: must be a positive finite number"):
        time_optimal(winch_robot, (500, 500), (600, 500), v_max_mm_s=-1.0)
    with pytest.raises(InputError, match="ends_mm: must match starts_mm"):
        time_optimal_profiles(winch_robot, [(1, 2), (3, 4)], [(5, 6)])


points = st.tuples(st.floats(120, 1880), st.floats(120, 1380))


@given(
    start=points,
    end=points,
    mass=st.floats(0.5, 15),
    tension_max=st.floats(60, 400),
    speed=st.floats(50, 1500),
    accel=st.floats(30, 20_000),
    sensor=st.floats(100, 2000),
    rate=st.sampled_from([10.0, 100.0, 1000.0, 10_000.0]),
    cartesian=st.sampled_from([None, (150.0, None), (None, 400.0), (300.0, 2000.0)]),
)
def test_every_feasible_plan_passes_every_check(
    start, end, mass, tension_max, speed, accel, sensor, rate, cartesian
) -> None:
    assume(np.hypot(end[0] - start[0], end[1] - start[1]) > 1.0)
    robot = RobotConfig(
        platform_mass_kg=mass,
        tension_max_n=tension_max,
        cable_speed_max_mm_s=speed,
        cable_accel_max_mm_s2=accel,
        sensor_speed_max_mm_s=sensor,
    )
    rest = driven_tensions_n(robot, [start, end], np.zeros((2, 2)))
    assume(((rest >= robot.tension_min_n) & (rest <= robot.tension_max_n)).all())
    spec: dict[str, object] = {"kind": "time_optimal"}
    if cartesian is not None:
        for key, value in zip(("v_max_mm_s", "a_max_mm_s2"), cartesian, strict=True):
            if value is not None:
                spec[key] = value
    plan = plan_mission(_mission([start, end], spec, rate), robot, raise_on_violation=False)
    words = plan.segments[0].limited_by
    if words[0].startswith("infeasible"):  # the path crosses poses no motion can hold
        return
    assert plan.violations == []
    speed = np.hypot(*plan.velocity_mm_s.T)
    assert speed[0] == 0.0 and speed[-1] == pytest.approx(0.0, abs=1e-9)
    assert plan.position_mm[-1].tolist() == [end[0], end[1]]
    assert all(w.split(" from ")[0][len("limited by ") :] in LIMIT_NAMES for w in words)


def test_mission_files_take_time_optimal_without_cartesian_limits(tmp_path: Path) -> None:
    spec = ProfileSpec(kind="time_optimal")
    assert spec.v_max_mm_s is None and spec.a_max_mm_s2 is None
    data = json.loads((MISSIONS / "paper_example.json").read_text())
    data["profile"] = {"kind": "time_optimal"}
    path = tmp_path / "fast.json"
    path.write_text(json.dumps(data))
    mission = Mission.load(path)
    assert mission.profile == spec
    mission.save(tmp_path / "copy.json")
    assert json.loads((tmp_path / "copy.json").read_text())["profile"] == {"kind": "time_optimal"}
    assert ProfileSpec(kind="time_optimal", v_max_mm_s=150, a_max_mm_s2=300).v_max_mm_s == 150


@pytest.mark.parametrize(
    ("profile", "message"),
    [
        ({"kind": "trapezoid", "v_max_mm_s": 200}, "a_max_mm_s2 is required for the trapezoid"),
        ({"kind": "equal_thirds", "a_max_mm_s2": 200}, "v_max_mm_s is required for the equal_th"),
        ({"kind": "trapezoid"}, "v_max_mm_s and a_max_mm_s2 are required for the trapezoid"),
        ({"kind": "time_optimal", "j_max_mm_s3": 5}, "j_max_mm_s3 applies to the s_curve profile"),
        ({"kind": "time_optimal", "v_max_mm_s": 0}, "v_max_mm_s: Input should be greater than 0"),
        ({"kind": "time_optimal", "v_max_mm_s": "200"}, "v_max_mm_s: Input should be a valid"),
        ({"kind": "time_optimal", "speed": 1}, "profile.speed: Extra inputs are not permitted"),
    ],
)
def test_profile_limits_are_checked_per_kind(tmp_path: Path, profile, message) -> None:
    data = json.loads((MISSIONS / "paper_example.json").read_text())
    data["profile"] = profile
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(MissionFileError, match=message):
        Mission.load(path)


def test_non_finite_limits_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "nan.json"
    path.write_text(
        '{"name": "m", "waypoints": [{"x_mm": 1, "y_mm": 1}],'
        ' "profile": {"kind": "time_optimal", "a_max_mm_s2": NaN}}'
    )
    with pytest.raises(MissionFileError, match="profile.a_max_mm_s2: must be a finite number"):
        Mission.load(path)


def test_the_summary_printer_shows_the_kind_and_the_binding_limits(tmp_path: Path) -> None:
    data = json.loads((MISSIONS / "paper_example.json").read_text())
    data["profile"] = {"kind": "time_optimal"}
    path = tmp_path / "fast.json"
    path.write_text(json.dumps(data))
    result = subprocess.run(
        [sys.executable, "-m", "cdpr_core", str(path)], capture_output=True, text=True, cwd=ROOT
    )
    assert result.returncode == 0, result.stderr
    assert "profile      time_optimal, cable and tension limits from the robot" in result.stdout
    assert "limited by L3 acceleration from 0.00 to" in result.stdout
