"""Engine errors cross process boundaries (the console plans in a worker) intact."""

from __future__ import annotations

import pickle

import pytest

from cdpr_core import (
    InputError,
    KinematicsError,
    Mission,
    MissionFileError,
    PlanningError,
    RobotConfig,
    plan_mission,
)
from cdpr_core.errors import FieldProblem


def roundtrip(exc: Exception) -> Exception:
    return pickle.loads(pickle.dumps(exc))  # noqa: S301  (our own bytes)


def test_planning_error_keeps_its_violations_plan_and_message(robot: RobotConfig) -> None:
    fast = Mission.model_validate(
        {
            "name": "too fast",
            "waypoints": [{"x_mm": 400, "y_mm": 900}, {"x_mm": 1600, "y_mm": 900}],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 900, "a_max_mm_s2": 400},
        }
    )
    with pytest.raises(PlanningError) as caught:
        plan_mission(fast, robot)
    back = roundtrip(caught.value)
    assert isinstance(back, PlanningError)
    assert back.violations == caught.value.violations and back.violations
    assert str(back) == str(caught.value)
    assert back.plan is not None and back.plan.plan_id == caught.value.plan.plan_id  # type: ignore[union-attr]


def test_mission_file_error_keeps_its_path_and_problems() -> None:
    error = MissionFileError("m.json", [FieldProblem("waypoints.0.x_mm", "must be a number")])
    back = roundtrip(error)
    assert isinstance(back, MissionFileError)
    assert back.path == "m.json"
    assert back.problems == error.problems
    assert str(back) == str(error) == "m.json: waypoints.0.x_mm: must be a number"


def test_input_and_kinematics_errors_keep_their_fields() -> None:
    back = roundtrip(InputError("must be positive", "profile.v_max_mm_s"))
    assert isinstance(back, InputError) and back.field == "profile.v_max_mm_s"
    assert str(back) == "profile.v_max_mm_s: must be positive"
    kin = roundtrip(KinematicsError("circles do not meet", [3, 4]))
    assert isinstance(kin, KinematicsError) and kin.samples == [3, 4]
