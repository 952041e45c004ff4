"""The picture waits for a still platform: whole runs through the dispatcher and CaptureJobs
on the compliant installation (polyester rope, 0.047 mm/px, 20 ms), real SQLite, the
simulated drive swaying on its elastic cables."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.camera import WallScene
from app.camera.worker import RenderWorker
from app.drive import SimulatedDrive, SimulatorConfig
from app.runs import Dispatcher, RunStore
from app.runs.captures import CaptureJobs
from cdpr_core import Mission, Plan, Plant, ProfileSpec, RobotConfig, Waypoint, plan_mission

from ...conftest import MISSIONS
from .conftest import tick_until

START_MM = (1500.0, 1000.0)
TOP_CENTRE_MM = (1500.0, 1500.0)  # the soft corner of the workspace: 4.1 Hz, vertical


@pytest.fixture
def compliant() -> RobotConfig:
    robot = RobotConfig.load(MISSIONS / "robot_compliant.json")
    return robot.model_copy(update={"home_x_mm": START_MM[0], "home_y_mm": START_MM[1]})


@pytest.fixture
def scene() -> WallScene:
    return WallScene.load(Plant.load(MISSIONS / "plant.json"), MISSIONS / "wall_defects.json")


def _cameras(
    store: RunStore, scene: WallScene, robot: RobotConfig, tmp_path: Path, step_mm: float = 0.0
) -> CaptureJobs:
    worker = RenderWorker(scene, robot.camera, tmp_path)
    return CaptureJobs(store, scene, worker, tmp_path, sensor_step_mm=step_mm)


@pytest.fixture
def cameras(
    store: RunStore, scene: WallScene, compliant: RobotConfig, tmp_path: Path
) -> Iterator[CaptureJobs]:
    jobs = _cameras(store, scene, compliant, tmp_path)
    yield jobs
    jobs.close()


def _plan(robot: RobotConfig, dwell_s: float) -> Plan:
    """A hard trapezoid up into the top centre: it stops with sway to spare."""
    mission = Mission(
        name="up to the top centre",
        waypoints=[
            Waypoint(x_mm=START_MM[0], y_mm=START_MM[1]),
            Waypoint(x_mm=TOP_CENTRE_MM[0], y_mm=TOP_CENTRE_MM[1], dwell_s=dwell_s, label="weld"),
        ],
        profile=ProfileSpec(kind="trapezoid", v_max_mm_s=200, a_max_mm_s2=400),
    )
    return plan_mission(mission, robot)


def _run(robot: RobotConfig, store: RunStore, cameras: CaptureJobs, plan: Plan) -> dict[str, Any]:
    drive = SimulatedDrive(robot, SimulatorConfig(sway=True))
    drive.enable()
    drive.home()
    dispatcher = Dispatcher(drive, store, robot, clock="simulated", cameras=cameras)
    try:
        run_id = dispatcher.dispatch(plan).run_id
        tick_until(dispatcher, lambda: dispatcher.current_run() is None, max_ticks=20_000)
        assert cameras.wait_idle(60)
        report = dispatcher.report(run_id)
    finally:
        dispatcher.stop()
    assert report["run"]["state"] == "completed", report["run"]
    (defect,) = report["defects"]
    return dict(defect)


def test_a_capture_forced_at_arrival_blurs_and_the_gated_one_is_sharp_on_time(
    compliant: RobotConfig, store: RunStore, cameras: CaptureJobs
) -> None:
    # A dwell of one exposure leaves no time to settle: the picture is taken at arrival.
    forced = _run(compliant, store, cameras, _plan(compliant, compliant.camera.exposure_s))
    picture = forced["capture"]
    assert forced["settle_s"] == pytest.approx(0.0, abs=0.002)
    assert forced["settled"] is False and picture["settled"] is False
    assert "not settled by the dwell's last exposure" in picture["settle_note"]
    assert "still swaying" in picture["settle_note"]
    assert not picture["sharp"] and picture["blur_px"] > compliant.camera.max_blur_px

    plan = _plan(compliant, 4.0)
    predicted = float(plan.settle.settle_s[0])
    assert predicted > 1.0  # the top centre of the soft installation sways for seconds
    gated = _run(compliant, store, cameras, plan)
    picture = gated["capture"]
    assert gated["settled"] is True and picture["settle_source"] == "string pots"
    assert picture["sharp"] and picture["blur_px"] < compliant.camera.max_blur_px
    assert picture["predicted_settle_s"] == pytest.approx(predicted)
    print(f"settle_s predicted {predicted:.3f} s, gated {gated['settle_s']:.3f} s")
    assert gated["settle_s"] == pytest.approx(predicted, rel=0.2)


def test_sensors_too_coarse_for_the_blur_limit_wait_the_plans_prediction(
    compliant: RobotConfig, store: RunStore, scene: WallScene, tmp_path: Path
) -> None:
    # 0.1 mm steps are 2 px of the compliant camera's 0.047 mm/px: they cannot tell.
    cameras = _cameras(store, scene, compliant, tmp_path, step_mm=0.1)
    try:
        plan = _plan(compliant, 4.0)
        defect = _run(compliant, store, cameras, plan)
    finally:
        cameras.close()
    picture = defect["capture"]
    assert picture["settle_source"] == "model" and defect["settled"] is True
    assert defect["settle_s"] == pytest.approx(float(plan.settle.settle_s[0]), abs=0.002)
    assert "cannot tell" in picture["settle_note"]
    assert picture["sharp"]


def test_a_rigid_platform_is_photographed_once_the_gate_has_its_history(
    store: RunStore, scene: WallScene, tmp_path: Path
) -> None:
    """The default robot with a near-rigid rope: still at arrival, so the wait is only the
    gate's own history (half the stop's lowest period and one exposure)."""
    robot = RobotConfig.load(MISSIONS / "robot.json")
    rigid = robot.model_copy(
        update={"cable_axial_stiffness_n": 1e12, "home_x_mm": 1000.0, "home_y_mm": 800.0}
    )
    mission = Mission(
        name="rigid",
        waypoints=[Waypoint(x_mm=1000, y_mm=800), Waypoint(x_mm=1300, y_mm=900, dwell_s=0.5)],
        profile=ProfileSpec(kind="trapezoid", v_max_mm_s=200, a_max_mm_s2=400),
    )
    plan = plan_mission(mission, rigid)
    cameras = _cameras(store, scene, rigid, tmp_path)
    try:
        defect = _run(rigid, store, cameras, plan)
    finally:
        cameras.close()
    mode_hz = float(plan.settle.frequency_hz[0, 0])
    history_s = 0.5 / mode_hz + rigid.camera.exposure_s
    assert defect["settled"] is True
    assert defect["settle_s"] == pytest.approx(history_s, abs=0.002)
    assert defect["capture"]["sharp"]
    # 60 ms after arrival the servo is still closing the last hundredths of a millimetre
    np.testing.assert_allclose(defect["capture"]["pose_mm"], [1300, 900], atol=0.05)


@pytest.mark.parametrize("step_mm", [-0.1, float("nan"), float("inf")])
def test_a_bad_sensor_step_is_refused_in_words(
    store: RunStore, scene: WallScene, compliant: RobotConfig, tmp_path: Path, step_mm: float
) -> None:
    with pytest.raises(ValueError, match="sensor_step_mm must be a finite number >= 0 mm"):
        CaptureJobs(store, scene, None, tmp_path, sensor_step_mm=step_mm)  # type: ignore[arg-type]
