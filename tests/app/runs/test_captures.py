"""Captures through a run: true poses over the exposure, rendered in the worker, recorded."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.camera import WallScene, decode_png, load_png
from app.camera.worker import RenderWorker
from app.drive import SimulatedDrive
from app.drive.simulator import SimulatorConfig
from app.runs import Dispatcher, RunStore
from app.runs.captures import (
    STOPPED_BEFORE_RENDERED,
    CaptureJobs,
    build_captures,
    camera_scene,
)
from app.runs.models import RunInfo, RunState, utc_now
from app.settings import Settings
from cdpr_core import Plan, Plant, RobotConfig

from ...conftest import MISSIONS
from .conftest import tick_until


@pytest.fixture
def scene() -> WallScene:
    return WallScene.load(Plant.load(MISSIONS / "plant.json"), MISSIONS / "wall_defects.json")


@pytest.fixture
def cameras(
    store: RunStore, scene: WallScene, robot: RobotConfig, tmp_path: Path
) -> Iterator[CaptureJobs]:
    jobs = CaptureJobs(store, scene, RenderWorker(scene, robot.camera, tmp_path), tmp_path)
    yield jobs
    jobs.close()


def run_to_end(dispatcher: Dispatcher, plan: Plan) -> str:
    run_id = dispatcher.dispatch(plan).run_id
    tick_until(dispatcher, lambda: dispatcher.current_run() is None, max_ticks=5000)
    return run_id


def test_every_dwell_gets_a_sharp_picture_from_the_true_pose(
    robot: RobotConfig,
    store: RunStore,
    cameras: CaptureJobs,
    dwell_plan: Plan,
    tmp_path: Path,
) -> None:
    # Sensor noise on the string pots: the estimate differs from the truth, the picture not.
    drive = SimulatedDrive(robot, SimulatorConfig(sensor_noise_mm=0.3, seed=5))
    drive.enable()
    drive.home()
    dispatcher = Dispatcher(drive, store, robot, clock="simulated", cameras=cameras)
    try:
        run_id = run_to_end(dispatcher, dwell_plan)
    finally:
        dispatcher.stop()
    assert cameras.wait_idle(60)
    listing = cameras.listing(run_id)
    assert [c["waypoint"] for c in listing] == [0, 1, 2]
    for entry, waypoint in zip(listing, dwell_plan.waypoints, strict=True):
        assert entry["state"] == "stored" and entry["image_present"], entry
        assert entry["pose_source"] == "true" and entry["exposure_complete"]
        assert entry["n_poses"] == round(robot.camera.exposure_ms) + 1  # 1 kHz, 5 ms
        assert entry["sharp"] and entry["blur_px"] < 0.05
        # At rest on the waypoint: the picture is centred on the target.
        np.testing.assert_allclose(entry["pose_mm"], [waypoint.x_mm, waypoint.y_mm], atol=0.05)
        assert entry["estimate_mm"] is not None
        error = np.asarray(entry["pose_mm"]) - np.asarray(entry["estimate_mm"])
        np.testing.assert_allclose(entry["position_error_xy_mm"], error)
        assert entry["position_error_mm"] == pytest.approx(float(np.hypot(*error)))
        assert entry["position_error_mm"] > 0  # the noisy pots
        assert entry["tubes"] and entry["footprint_frame_mm"][0] < waypoint.x_mm
        image = decode_png(load_png(tmp_path, entry["image"]))
        assert image.shape == (robot.camera.height_px, robot.camera.width_px)
    report = dispatcher.report(run_id)
    capture = report["defects"][1]["capture"]
    assert capture["url"] == f"/api/v1/runs/{run_id}/captures/1"
    assert capture["sharp"] and capture["image_present"]
    assert {"blur_px", "sharpness"} <= capture.keys()


def test_the_records_survive_a_restart_and_a_deleted_file_is_said(
    robot: RobotConfig,
    drive: SimulatedDrive,
    store: RunStore,
    cameras: CaptureJobs,
    dwell_plan: Plan,
    scene: WallScene,
    tmp_path: Path,
) -> None:
    dispatcher = Dispatcher(drive, store, robot, clock="simulated", cameras=cameras)
    try:
        run_id = run_to_end(dispatcher, dwell_plan)
    finally:
        dispatcher.stop()
    assert cameras.wait_idle(60)
    before = cameras.listing(run_id)
    store.close()
    again = RunStore(tmp_path / "runs.sqlite3")
    try:
        restarted = CaptureJobs(again, scene, RenderWorker(scene, robot.camera, tmp_path), tmp_path)
        after = restarted.listing(run_id)
        assert after == before
        (tmp_path / "captures" / after[0]["image"][:2] / f"{after[0]['image']}.png").unlink()
        gone = restarted.listing(run_id)[0]
        assert not gone["image_present"]
        assert "missing from the data folder" in gone["image_note"]
        restarted.close()
    finally:
        again.close()


def test_a_capture_while_moving_is_flagged_not_sharp(
    robot: RobotConfig, store: RunStore, cameras: CaptureJobs, dwell_plan: Plan
) -> None:
    """The exposure window takes whatever the true path did: here the platform is pushed
    off its dwell (a simulated trace moving at 200 mm/s during the exposure) while the
    string pots read it still, so the settle gate opens the window once it has seen a
    history of stillness (half a 10 Hz period and one exposure: 55 ms)."""
    drive = SimulatedDrive(robot)
    drive.enable()
    drive.home()
    trace = drive.sync(100)
    t = trace.t_s - trace.t_s[0]
    moving = np.column_stack([1000 + 200.0 * t, np.full(t.size, 1000.0)])
    trace = replace(trace, true_mm=moving)
    store.create_run(
        _info("r1", dwell_plan), dwell_plan.summary(), dwell_plan.mission.to_json(), []
    )
    defect = {"waypoint": 0, "label": "tube 1", "target_mm": [1000.0, 1000.0], "dwell_s": 0.5}
    cameras.expose("r1", defect, trace, 2)
    cameras.observe("r1", trace)
    assert cameras.wait_idle(60)
    (entry,) = cameras.listing("r1")
    expected = 200.0 * robot.camera.exposure_s / robot.camera.mm_per_px
    assert entry["blur_px"] == pytest.approx(expected, rel=0.1)
    assert not entry["sharp"]
    assert entry["settled"] and entry["settle_source"] == "string pots"
    assert entry["settle_s"] == pytest.approx(0.055, abs=0.0015)


def _info(run_id: str, plan: Plan) -> RunInfo:
    return RunInfo(
        run_id=run_id,
        plan_id=plan.plan_id,
        mission_name=plan.mission.name,
        state=RunState.QUEUED,
        progress=0.0,
        created_at=utc_now(),
        started_at=None,
        ended_at=None,
        reason=None,
        stopping=False,
    )


def test_a_capture_left_pending_by_a_stopped_console_is_failed_in_words_at_the_next_start(
    robot: RobotConfig, store: RunStore, dwell_plan: Plan, tmp_path: Path
) -> None:
    store.create_run(
        _info("r2", dwell_plan), dwell_plan.summary(), dwell_plan.mission.to_json(), []
    )
    defect = {"waypoint": 1, "label": "tube 7", "target_mm": [1500.0, 900.0], "dwell_s": 1.0}
    store.put_capture("r2", 1, "pending", defect)  # the window opened, then the console died
    settings = Settings(data_dir=tmp_path, api_tokens={"t": "operator"}, enable_scene=False)
    jobs = build_captures(
        settings, robot, store, camera_scene(settings, Plant.load(MISSIONS / "plant.json"))
    )
    try:
        (entry,) = jobs.listing("r2")
        assert entry["state"] == "failed" and entry["url"] is None
        assert entry["image_note"] == f"no picture: {STOPPED_BEFORE_RENDERED}"
    finally:
        jobs.close()
