"""The settle gate: blur measured from positions, bad histories refused in words, and on the
swaying simulator a picture at arrival is blurred while the gated one is sharp, when the
plan said it would be."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.drive import SimulatedDrive, SimulatorConfig
from app.runs.settle_gate import first_sharp_s, settle_gate, window_blur_px
from cdpr_core import CameraSpec, Mission, RobotConfig, plan_mission
from cdpr_core.settle import predict_settle

from ...conftest import MISSIONS

CAMERA = CameraSpec()  # 0.141 mm/px, 5 ms, 1 px


def _line(speed_mm_s: float, duration_s: float = 0.05, rate_hz: float = 1000.0):
    t = np.arange(round(duration_s * rate_hz) + 1) / rate_hz
    return t, np.column_stack([1000 + speed_mm_s * t, np.full_like(t, 900.0)])


def test_at_rest_is_sharp() -> None:
    t, p = _line(0.0)
    verdict = settle_gate(t, p, CAMERA)
    assert verdict.sharp and verdict.blur_px == 0.0 and verdict.source == "string pots"
    assert "sharp" in verdict.reason


def test_blur_of_a_constant_speed_is_speed_times_exposure_over_scale() -> None:
    t, p = _line(20.0)  # 20 mm/s over 5 ms: 0.1 mm, 0.71 px
    blur = window_blur_px(t, p, CAMERA)
    expected = 20.0 * CAMERA.exposure_s / CAMERA.mm_per_px
    np.testing.assert_allclose(blur[: -round(CAMERA.exposure_ms)], expected, rtol=1e-9)
    assert np.isnan(blur[-1])  # that exposure runs past the record
    assert settle_gate(t, p, CAMERA).sharp
    t, p = _line(40.0)  # 1.42 px
    verdict = settle_gate(t, p, CAMERA)
    assert not verdict.sharp
    assert verdict.blur_px == pytest.approx(2 * expected)
    assert "still swaying" in verdict.reason


def test_a_sway_is_judged_at_its_fastest() -> None:
    # 0.05 mm at 20 Hz: 6.3 mm/s at its fastest, 0.22 px in 5 ms; at the turning point
    # the platform hardly moves, so a history of one exposure there looks sharper.
    t = np.arange(0, 0.03, 0.001)
    w = 2 * math.pi * 20
    p = np.column_stack([1000 + 0.05 * np.sin(w * t), np.full_like(t, 900.0)])
    verdict = settle_gate(t, p, CAMERA)
    assert verdict.blur_px == pytest.approx(
        0.05 * w * CAMERA.exposure_s / CAMERA.mm_per_px, rel=0.05
    )


def test_coarse_sensors_hand_over_to_the_model() -> None:
    t, p = _line(0.0)
    verdict = settle_gate(t, p, CAMERA, sensor_resolution_mm=0.1)  # 0.71 px a step
    assert not verdict.sharp and verdict.source == "model"
    assert "too coarse" in verdict.reason and "settle_s" in verdict.reason


@pytest.mark.parametrize(
    ("t_s", "position_mm", "words"),
    [
        (np.arange(3) / 1000, np.zeros((3, 2)), "shorter than the camera's 5 ms exposure"),
        (np.arange(10) / 1000, np.zeros((9, 2)), "position_mm must have shape"),
        (np.zeros(10), np.zeros((10, 2)), "t_s must increase"),
        (np.arange(10) / 1000, np.full((10, 2), np.nan), "finite"),
        (np.zeros((10, 2)), np.zeros((10, 2)), "t_s must be a 1-D array"),
    ],
)
def test_a_history_it_cannot_judge_is_refused_in_words(t_s, position_mm, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        settle_gate(t_s, position_mm, CAMERA)


def test_negative_resolution_refused() -> None:
    t, p = _line(0.0)
    with pytest.raises(ValueError, match="sensor_resolution_mm"):
        settle_gate(t, p, CAMERA, sensor_resolution_mm=-1.0)


def test_on_the_swaying_simulator_the_gate_waits_as_the_plan_predicts() -> None:
    # The compliant installation (0.047 mm/px, 20 ms), a trapezoid to near the soft top
    # centre: the picture forced at arrival is blurred, the gated one is sharp, and the
    # gated settle time is the plan's prediction within 20 %.
    robot = RobotConfig.load(MISSIONS / "robot_compliant.json").model_copy(
        update={"home_x_mm": 900.0, "home_y_mm": 1000.0}
    )
    mission = Mission.model_validate(
        {
            "name": "to_the_top_centre",
            "waypoints": [
                {"x_mm": 900, "y_mm": 1000},
                {"x_mm": 1500, "y_mm": 1550, "dwell_s": 3.0, "label": "crack"},
            ],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 200},
        }
    )
    plan = plan_mission(mission, robot)
    predicted = predict_settle(plan)
    assert predicted.settle_s[0] > 0.5
    drive = SimulatedDrive(robot, SimulatorConfig(sway=True))
    drive.enable()
    drive.home()
    t0 = drive.telemetry().t_s
    drive.stream_setpoints(plan.setpoints_mm)
    drive.end_stream()
    trace = drive.sync(plan.t_s.size)
    assert trace.true_mm is not None
    t = trace.t_s - t0 - 1e-3  # plan time: sample j runs in cycle j + 1
    camera = robot.camera
    arrival_s = float(plan.t_s[plan.segments[0].last_sample])
    true_blur = window_blur_px(t, trace.true_mm, camera)
    at_arrival = true_blur[np.searchsorted(t, arrival_s - 1e-9)]
    assert at_arrival > camera.max_blur_px  # forced at arrival: blurred
    history_s = 0.5 / predicted.frequency_hz[0, 0] + camera.exposure_s
    sharp_s = first_sharp_s(t, trace.position_mm, camera, arrival_s, history_s)
    assert sharp_s is not None
    assert true_blur[np.searchsorted(t, sharp_s - 1e-9)] < camera.max_blur_px  # gated: sharp
    settle_s = sharp_s - arrival_s
    assert settle_s == pytest.approx(float(predicted.settle_s[0]), rel=0.2)
