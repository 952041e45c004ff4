"""Input shaping on every profile kind, and the plan's settle prediction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from cdpr_core import InputError, Mission, Plan, RobotConfig, plan_mission, trapezoid
from cdpr_core.settle import predict_settle, residual_after_stops, settle_times_s
from cdpr_core.shaping import Shaped, shaper_impulses
from cdpr_core.sway import modes

from ..conftest import MISSIONS

PROFILES = {
    "trapezoid": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 200},
    "equal_thirds": {"kind": "equal_thirds", "v_max_mm_s": 200, "a_max_mm_s2": 200},
    "s_curve": {"kind": "s_curve", "v_max_mm_s": 200, "a_max_mm_s2": 200, "j_max_mm_s3": 1000},
    "time_optimal": {"kind": "time_optimal", "v_max_mm_s": 200, "a_max_mm_s2": 200},
}


@pytest.fixture
def compliant() -> RobotConfig:
    return RobotConfig.load(MISSIONS / "robot_compliant.json")


def _mission(profile: dict[str, object], shaping: str | None = None) -> Mission:
    spec = dict(profile) if shaping is None else {**profile, "shaping": shaping}
    return Mission.model_validate(
        {
            "name": "to_the_top_centre",
            "waypoints": [
                {"x_mm": 900, "y_mm": 1000},
                {"x_mm": 1500, "y_mm": 1550, "dwell_s": 2.0, "label": "top centre"},
            ],
            "profile": spec,
        }
    )


@pytest.mark.parametrize("kind", list(PROFILES))
def test_zv_cuts_the_modelled_residual_by_90_percent(compliant: RobotConfig, kind: str) -> None:
    def lowest_residual_mm(plan: Plan, along_path: bool) -> float:
        segment = plan.segments[0]
        first, last = np.array([segment.first_sample]), np.array([segment.last_sample])
        _, residual, _, _ = residual_after_stops(
            compliant, plan.t_s, plan.position_mm, plan.accel_mm_s2, first, last, along_path
        )
        return float(residual[0, 0])

    plain = plan_mission(_mission(PROFILES[kind]), compliant)
    shaped = plan_mission(_mission(PROFILES[kind], "zv"), compliant)
    # the mode the shaper is tuned to: the stop pose's lowest
    assert lowest_residual_mm(plain, False) > 0.01  # a real residual to cut (mm)
    assert lowest_residual_mm(shaped, False) <= 0.1 * lowest_residual_mm(plain, False)
    # along the path the frequency drifts from the stop's, so less is cut (80-85 % here)
    assert lowest_residual_mm(shaped, True) <= 0.25 * lowest_residual_mm(plain, True)


@pytest.mark.parametrize("shaping", ["zv", "zvd"])
@pytest.mark.parametrize("kind", list(PROFILES))
def test_shaped_plans_are_checked_and_longer_by_the_shaper(
    compliant: RobotConfig, kind: str, shaping: str
) -> None:
    plain = plan_mission(_mission(PROFILES[kind]), compliant)
    shaped = plan_mission(_mission(PROFILES[kind], shaping), compliant)
    assert shaped.feasible
    stop = modes(compliant, [[1500, 1550]])
    half_period_s = math.pi / stop.damped_omega_rad_s[0, 0]
    extra = shaped.duration_s - plain.duration_s
    expected = half_period_s * (1 if shaping == "zv" else 2)
    assert extra == pytest.approx(expected, abs=2e-3)  # whole control cycles
    np.testing.assert_allclose(shaped.position_mm[-1], [1500, 1550])
    assert np.abs(shaped.velocity_mm_s[-1]).max() == 0.0
    # convex combinations of the base: never faster, never harder
    assert np.abs(shaped.velocity_mm_s).max() <= np.abs(plain.velocity_mm_s).max() * (1 + 1e-6)
    assert np.abs(shaped.accel_mm_s2).max() <= np.abs(plain.accel_mm_s2).max() * (1 + 1e-6)


def test_shaped_limits_are_checked_like_any_plan(compliant: RobotConfig) -> None:
    # A shaped plan that breaks a cable limit is refused with the violation, not clamped.
    fast = {"kind": "trapezoid", "v_max_mm_s": 2000, "a_max_mm_s2": 5000}
    plan = plan_mission(_mission(fast, "zv"), compliant, raise_on_violation=False)
    assert not plan.feasible
    assert any("limit" in v.message for v in plan.violations)


def test_shaper_impulses_by_the_formula() -> None:
    zeta, omega = 0.05, 2 * math.pi * 4
    k = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    amplitudes, times = shaper_impulses("zv", omega, zeta)
    assert amplitudes == pytest.approx((1 / (1 + k), k / (1 + k)))
    assert times == pytest.approx((0.0, math.pi / (omega * math.sqrt(1 - zeta**2))))
    amplitudes, times = shaper_impulses("zvd", omega, zeta)
    assert sum(amplitudes) == pytest.approx(1.0)
    assert len(times) == 3 and times[2] == pytest.approx(2 * times[1])


def test_shaped_profile_covers_the_distance_at_rest_outside() -> None:
    base = trapezoid(500.0, 200.0, 400.0)
    shaped = Shaped(base, (0.5, 0.5), (0.0, 0.1))
    s, v, a = shaped.evaluate(np.array([-1.0, 0.0, shaped.duration_s, shaped.duration_s + 1]))
    np.testing.assert_allclose(s, [0, 0, 500, 500])
    np.testing.assert_allclose(v, 0, atol=1e-12)
    np.testing.assert_allclose(a[[0, 3]], 0)


def test_shaping_on_a_pose_without_a_mode_is_refused(robot: RobotConfig) -> None:
    mission = Mission.model_validate(
        {
            "name": "to_the_top_edge",
            "waypoints": [{"x_mm": 1000, "y_mm": 1000}, {"x_mm": 1000, "y_mm": 1500}],
            "profile": {**PROFILES["trapezoid"], "shaping": "zv"},
        }
    )
    with pytest.raises(InputError, match="no vibration mode to tune a shaper to") as info:
        plan_mission(mission, robot)
    assert info.value.field == "profile.shaping"


def test_unknown_shaper_refused() -> None:
    with pytest.raises(ValidationError, match="shaping"):
        _mission({**PROFILES["trapezoid"], "shaping": "zvdd"})
    with pytest.raises(InputError, match="unknown shaper"):
        shaper_impulses("ei", 10.0, 0.02)


def test_settle_prediction_default_robot_never_blurs(robot: RobotConfig) -> None:
    mission = Mission.load(MISSIONS / "paper_example.json")
    settle = predict_settle(plan_mission(mission, robot))
    assert (settle.blur_px_at_arrival < robot.camera.max_blur_px).all()
    assert (settle.settle_s == 0).all()


def test_settle_prediction_compliant_trapezoid_waits(compliant: RobotConfig) -> None:
    plan = plan_mission(_mission(PROFILES["trapezoid"]), compliant)
    settle = predict_settle(plan)
    assert settle.blur_px_at_arrival[0] > compliant.camera.max_blur_px
    assert settle.settle_s[0] > 0
    # the bound at settle_s is the camera's limit, by construction
    decayed = settle.residual_speed_mm_s[0] * np.exp(-settle.decay_per_s[0] * settle.settle_s[0])
    speed = np.sqrt((decayed**2).sum())  # the modes move at right angles
    blur = speed * compliant.camera.exposure_s / compliant.camera.mm_per_px
    assert blur == pytest.approx(compliant.camera.max_blur_px, rel=1e-6)
    summary = plan.summary()["settle"]
    assert summary["stops"][0]["label"] == "top centre"
    assert summary["stops"][0]["settle_s"] == pytest.approx(float(settle.settle_s[0]))
    expected_last = settle.arrival_s[0] + settle.settle_s[0] + settle.exposure_s
    assert summary["time_to_last_sharp_s"] == pytest.approx(expected_last)


def test_settle_time_of_one_mode_is_the_log_decrement(compliant: RobotConfig) -> None:
    cam = compliant.camera
    blur_per_mm_s = cam.exposure_s / cam.mm_per_px
    speed = np.array([[8.0 / blur_per_mm_s, 0.0]])  # 8 px at arrival, one mode
    decay = np.array([[0.5, 1.0]])
    expected = math.log(8.0 / cam.max_blur_px) / 0.5
    assert settle_times_s(speed, decay, cam)[0] == pytest.approx(expected, rel=1e-9)


def test_compare_settle_ranks_by_the_last_sharp_picture(compliant: RobotConfig) -> None:
    from cdpr_core.settle_options import compare_settle

    options = compare_settle(_mission(PROFILES["trapezoid"]), compliant)
    kinds = {(o.kind, o.shaping) for o in options}
    assert ("trapezoid", None) in kinds and ("time_optimal", "zvd") in kinds
    assert ("s_curve", None) not in kinds  # no j_max in the mission: not built
    ranked = [o.time_to_last_sharp_s for o in options if not o.refused]
    assert ranked == sorted(ranked)
    plain = next(o for o in options if (o.kind, o.shaping) == ("trapezoid", None))
    shaped = next(o for o in options if (o.kind, o.shaping) == ("trapezoid", "zv"))
    # near the soft top centre a ZV-shaped trapezoid reaches its sharp picture first
    assert plain.extra_hold_s == 0.0 and shaped.time_to_last_sharp_s < plain.time_to_last_sharp_s


def test_cli_prints_the_settle_comparison(capsys: pytest.CaptureFixture[str]) -> None:
    from cdpr_core.__main__ import main

    assert main([str(MISSIONS / "paper_example.json"), "--settle"]) == 0
    out = capsys.readouterr().out
    assert "last sharp s" in out and "zvd" in out and "equal_thirds" in out
    assert main([str(MISSIONS / "paper_example.json")]) == 0
    assert "lowest mode Hz" in capsys.readouterr().out
