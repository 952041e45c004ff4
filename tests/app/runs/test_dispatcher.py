"""The dispatcher: runs to completion, refuses what it must, pauses, aborts, records faults."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.api.drive_models import TelemetryFrame
from app.drive import DriveState, FaultKind, SimulatedDrive
from app.errors import ConflictError, NotFoundError
from app.runs import Dispatcher, RunState, RunStore
from cdpr_core import Mission, Plan, ProfileSpec, RobotConfig, plan_mission

from .conftest import drive_time_s, tick_until

R = RunState


def _idle(dispatcher: Dispatcher) -> bool:
    return dispatcher.current_run() is None


def _messages(dispatcher: Dispatcher, run_id: str) -> list[str]:
    return [e["message"] for e in dispatcher.events(run_id)]


def test_the_paper_mission_runs_to_completion_in_simulated_time(
    drive: SimulatedDrive, store: RunStore, robot: RobotConfig, paper_mission: Mission
) -> None:
    plan = plan_mission(paper_mission, robot)
    dispatcher = Dispatcher(drive, store, robot, clock="simulated")
    dispatcher.start()
    try:
        run = dispatcher.dispatch(plan)
        assert run.state is R.QUEUED and run.plan_id == plan.plan_id
        done = dispatcher.wait(run.run_id, timeout_s=60)
    finally:
        dispatcher.stop()
    assert done.state is R.COMPLETED and done.progress == 1.0
    assert done.started_at is not None and done.ended_at is not None
    states = [e["data"]["state"] for e in dispatcher.events(run.run_id) if e["kind"] == "state"]
    assert states == ["queued", "running", "completed"]
    rows = dispatcher.telemetry(run.run_id)
    mission = [r for r in rows if r["phase"] == "mission"]
    assert {r["phase"] for r in rows} >= {"approach", "mission"}  # home is not the start
    assert len(mission) == pytest.approx(plan.duration_s * 50, abs=3)  # about 50 Hz
    error = [np.hypot(r["x_mm"] - r["target_x_mm"], r["y_mm"] - r["target_y_mm"]) for r in mission]
    assert max(error) < 1.0  # the measured path stays on the plan
    record = store.run_record(run.run_id)
    assert record["plan_summary"]["plan_id"] == plan.plan_id
    assert record["mission"] == json.loads(plan.mission.to_json())
    np.testing.assert_allclose(record["last_position_mm"], [200.0, 1300.0], atol=0.2)


def test_each_dwell_gets_a_capture_and_the_report_lists_them(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    report = dispatcher.report(run.run_id)
    assert [d["label"] for d in report["defects"]] == ["tube 1", "tube 7", "waypoint 3"]
    assert report["n_captured"] == 3 and report["max_capture_error_mm"] < 0.5
    for defect, j in zip(report["defects"], range(3), strict=True):
        t_arrive = dwell_plan.t_s[dwell_plan.arrival_sample[j]]
        t_leave = dwell_plan.t_s[dwell_plan.departure_sample[j]]
        assert t_arrive <= defect["t_s"] <= t_leave  # the platform rests when it captures
        assert defect["status"] == "captured" and defect["captured_at"].endswith("+00:00")
    assert report["faults"] == [] and report["run"]["state"] == "completed"


def test_dispatch_refuses_a_drive_that_is_not_ready(
    store: RunStore, robot: RobotConfig, dwell_plan: Plan
) -> None:
    drive = SimulatedDrive(robot)
    dispatcher = Dispatcher(drive, store, robot, clock="simulated")
    drive.command("shutdown")
    drive.command("switch_on")
    with pytest.raises(ConflictError) as caught:
        dispatcher.dispatch(dwell_plan)
    assert (
        caught.value.detail == "the drive is switched_on but not enabled: enable it, then home it"
    )
    drive.enable()
    with pytest.raises(ConflictError, match="enabled but not homed: home it first"):
        dispatcher.dispatch(dwell_plan)
    drive.home()
    drive.inject_fault("power_loss")
    drive.sync(1)
    with pytest.raises(ConflictError, match="in fault .*reset the fault, enable the drive"):
        dispatcher.dispatch(dwell_plan)
    drive.fault_reset()
    drive.enable()
    drive.home()
    drive.quick_stop()
    with pytest.raises(ConflictError, match="is quick_stop_active but not enabled: enable it$"):
        dispatcher.dispatch(dwell_plan)
    assert store.list_runs() == []


def test_dispatch_refuses_a_platform_away_from_the_start_without_move_to_start(
    dispatcher: Dispatcher, robot: RobotConfig, paper_mission: Mission
) -> None:
    plan = plan_mission(paper_mission, robot)
    with pytest.raises(ConflictError, match=r"at \(1000.0, 1000.0\) mm, 854.4 mm from the mission"):
        dispatcher.dispatch(plan, move_to_start=False)


def test_dispatch_refuses_other_robots_and_infeasible_plans(
    dispatcher: Dispatcher, robot: RobotConfig, dwell_plan: Plan
) -> None:
    other = robot.model_copy(update={"platform_mass_kg": 5.0})
    with pytest.raises(ConflictError, match="different robot"):
        dispatcher.dispatch(plan_mission(dwell_plan.mission, other))
    slow = dwell_plan.mission.model_copy(
        update={"profile": ProfileSpec(kind="equal_thirds", v_max_mm_s=200, a_max_mm_s2=10)}
    )
    infeasible = plan_mission(slow, robot, raise_on_violation=False)
    with pytest.raises(ConflictError, match="infeasible"):
        dispatcher.dispatch(infeasible)


def test_a_second_dispatch_is_refused_while_a_run_is_active(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    first = dispatcher.dispatch(dwell_plan)
    with pytest.raises(ConflictError, match=f"run {first.run_id} is queued: one run at a time"):
        dispatcher.dispatch(dwell_plan)
    dispatcher.tick()
    with pytest.raises(ConflictError, match="is running: one run at a time"):
        dispatcher.dispatch(dwell_plan)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    second = dispatcher.dispatch(dwell_plan)  # free again once the first has ended
    assert dispatcher.list_runs()[0].run_id == second.run_id


def _on_segment_2(dispatcher: Dispatcher, plan: Plan) -> None:
    """Tick until the platform cruises on segment 2 (tube 7 -> waypoint 3)."""
    segment = plan.segments[1]
    mid = plan.t_s[segment.first_sample] + segment.duration_s / 2
    tick_until(dispatcher, lambda: drive_time_s(dispatcher) >= mid)


def _distance_to_line(points: np.ndarray, a: tuple, b: tuple) -> np.ndarray:
    a_, b_ = np.asarray(a), np.asarray(b)
    n = (b_ - a_) / np.linalg.norm(b_ - a_)
    d = points - a_
    return np.abs(d[:, 0] * n[1] - d[:, 1] * n[0])


def test_pause_holds_on_the_path_and_resume_finishes_the_mission(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    _on_segment_2(dispatcher, dwell_plan)
    paused = dispatcher.pause(run.run_id)
    assert paused.state is R.PAUSED and paused.reason == "paused by the operator"
    t_pause = drive_time_s(dispatcher)
    tick_until(dispatcher, lambda: dispatcher.drive.telemetry().at_rest)
    held = np.array(dispatcher.drive.telemetry().reference_position_mm)
    for _ in range(10):  # two seconds paused
        dispatcher.tick()
    np.testing.assert_allclose(dispatcher.drive.telemetry().reference_position_mm, held)
    segment = dwell_plan.segments[1]
    assert _distance_to_line(held[None, :], segment.start_mm, segment.end_mm)[0] < 1e-6
    rows = [r for r in dispatcher.telemetry(run.run_id) if r["t_s"] >= t_pause]
    stopping = np.array([[r["target_x_mm"], r["target_y_mm"]] for r in rows])
    assert _distance_to_line(stopping, segment.start_mm, segment.end_mm).max() < 1e-6
    resumed = dispatcher.resume(run.run_id)
    assert resumed.state is R.RUNNING
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.get_run(run.run_id).state is R.COMPLETED
    assert any(m.startswith("rejoining the path") for m in _messages(dispatcher, run.run_id))
    assert dispatcher.report(run.run_id)["n_captured"] == 3


def test_pause_and_resume_during_a_dwell_carry_on_without_a_rejoin(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    dwell_start = dwell_plan.t_s[dwell_plan.arrival_sample[1]]
    tick_until(dispatcher, lambda: drive_time_s(dispatcher) >= dwell_start + 0.2)
    dispatcher.pause(run.run_id)
    dispatcher.tick()
    dispatcher.resume(run.run_id)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.get_run(run.run_id).state is R.COMPLETED
    assert not any(m.startswith("rejoining") for m in _messages(dispatcher, run.run_id))


def test_invalid_transitions_are_refused_in_words(dispatcher: Dispatcher, dwell_plan: Plan) -> None:
    run = dispatcher.dispatch(dwell_plan)
    with pytest.raises(ConflictError, match="is queued: only a running run can pause"):
        dispatcher.pause(run.run_id)
    dispatcher.tick()
    with pytest.raises(ConflictError, match="is running: only a paused run can resume"):
        dispatcher.resume(run.run_id)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    with pytest.raises(ConflictError, match="is completed: it cannot pause"):
        dispatcher.pause(run.run_id)
    with pytest.raises(ConflictError, match="is completed: it cannot abort"):
        dispatcher.abort(run.run_id)
    with pytest.raises(NotFoundError, match="no run 'nope'"):
        dispatcher.abort("nope")
    with pytest.raises(NotFoundError):
        dispatcher.get_run("nope")


@pytest.mark.parametrize("how", ["abort", "emergency_stop"])
def test_abort_and_emergency_stop_decelerate_along_the_path_and_disable(
    dispatcher: Dispatcher, dwell_plan: Plan, how: str
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    _on_segment_2(dispatcher, dwell_plan)
    telemetry = dispatcher.drive.telemetry()
    start = np.array(telemetry.reference_position_mm)
    speed = dwell_plan.segments[1].peak_speed_mm_s
    if how == "abort":
        info = dispatcher.abort(run.run_id)
        assert info.reason == "aborted by the operator"
    else:
        dispatcher.emergency_stop()
        info = dispatcher.get_run(run.run_id)
        assert info.reason == "emergency stop"
    assert info.state is R.ABORTED and info.ended_at is not None
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.drive.state is DriveState.SWITCH_ON_DISABLED
    rest = np.array(dispatcher.drive.telemetry().reference_position_mm)
    decel = telemetry.quick_stop_decel_mm_s2
    assert decel == 400.0  # the mission's a_max
    assert np.linalg.norm(rest - start) <= speed**2 / (2 * decel) + 0.5
    segment = dwell_plan.segments[1]
    assert _distance_to_line(rest[None, :], segment.start_mm, segment.end_mm)[0] < 1e-6
    assert _messages(dispatcher, run.run_id)[-1] == "at rest: drive disabled"


def test_emergency_stop_is_accepted_with_no_run_and_in_fault(dispatcher: Dispatcher) -> None:
    dispatcher.emergency_stop()
    assert dispatcher.drive.state is DriveState.SWITCH_ON_DISABLED
    dispatcher.emergency_stop()
    dispatcher.drive.enable()
    dispatcher.drive.inject_fault("power_loss")
    dispatcher.tick()
    assert dispatcher.drive.state is DriveState.FAULT
    dispatcher.emergency_stop()
    assert dispatcher.drive.state is DriveState.FAULT


def test_emergency_stop_of_a_paused_run_and_abort_of_a_queued_one(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    queued = dispatcher.dispatch(dwell_plan)
    info = dispatcher.abort(queued.run_id)
    assert info.state is R.ABORTED and info.reason == "aborted by the operator before it started"
    assert _idle(dispatcher)
    run = dispatcher.dispatch(dwell_plan)
    _on_segment_2(dispatcher, dwell_plan)
    dispatcher.pause(run.run_id)
    dispatcher.emergency_stop()
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.get_run(run.run_id).state is R.ABORTED
    assert dispatcher.drive.state is DriveState.SWITCH_ON_DISABLED


FAULT_WORDS = {
    "following_error": "drive fault following_error",
    "slack_cable": "drive fault slack_cable",
    "overload": "drive fault overload",
    "sensor_dropout": "drive fault sensor_mismatch",
    "sensor_jump": "drive fault sensor_mismatch",
    "stalled_feeder": "drive quick stop: setpoint stream lost",
    "power_loss": "drive fault power_loss",
}


@pytest.mark.parametrize("kind", [k.value for k in FaultKind])
def test_a_fault_during_a_run_ends_it_stops_the_motion_and_is_recorded(
    dispatcher: Dispatcher, dwell_plan: Plan, kind: str
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    segment = dwell_plan.segments[1]
    dispatcher.drive.inject_fault(kind, after_s=float(dwell_plan.t_s[segment.first_sample]) + 1.0)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    info = dispatcher.get_run(run.run_id)
    assert info.state is R.FAULTED
    assert info.reason is not None and info.reason.startswith(FAULT_WORDS[kind])
    telemetry = dispatcher.drive.telemetry()
    assert telemetry.at_rest
    expected = DriveState.QUICK_STOP_ACTIVE if kind == "stalled_feeder" else DriveState.FAULT
    assert telemetry.state is expected
    report = dispatcher.report(run.run_id)
    code = "setpoint_stream_lost" if kind == "stalled_feeder" else telemetry.fault.code
    assert [f["code"] for f in report["faults"]] == [code]
    assert report["faults"][0]["emcy_code"].startswith("0x") and report["faults"][0]["message"]
    assert report["n_captured"] == 2  # tubes 1 and 7 came before the fault; waypoint 3 not
    assert report["defects"][2]["status"] == "missed"


def test_a_run_that_cannot_start_is_faulted(dispatcher: Dispatcher, dwell_plan: Plan) -> None:
    run = dispatcher.dispatch(dwell_plan)
    dispatcher.drive.disable()  # between dispatch and the first tick
    dispatcher.tick()
    info = dispatcher.get_run(run.run_id)
    assert info.state is R.FAULTED
    assert info.reason is not None and info.reason.startswith("the run could not start")


def test_listing_reading_and_the_live_snapshot(dispatcher: Dispatcher, dwell_plan: Plan) -> None:
    first = dispatcher.dispatch(dwell_plan)
    dispatcher.tick()
    snap = dispatcher.snapshot()
    assert snap.run_id == first.run_id and snap.run_state is R.RUNNING
    assert snap.drive.state is DriveState.OPERATION_ENABLED and snap.progress is not None
    assert 0 < snap.progress < 1 and snap.run is not None and snap.run.progress == snap.progress
    frame = json.loads(TelemetryFrame.of(snap).model_dump_json())  # JSON only at the socket
    assert frame["run_id"] == first.run_id and frame["drive"]["state"] == "operation_enabled"
    tick_until(dispatcher, lambda: _idle(dispatcher))
    second = dispatcher.dispatch(dwell_plan)
    assert [r.run_id for r in dispatcher.list_runs(10, 0)] == [second.run_id, first.run_id]
    assert [r.run_id for r in dispatcher.list_runs(1, 1)] == [first.run_id]
    assert dispatcher.list_runs(10, 0)[0].to_dict()["state"] == "queued"
    sample = dispatcher.telemetry(first.run_id)[10]
    assert {"t_s", "x_mm", "y_mm", "l1_mm", "t2_n", "following_error_l3_mm"} <= set(sample)


def test_stopping_the_console_interrupts_an_active_run(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    _on_segment_2(dispatcher, dwell_plan)
    dispatcher.stop()
    info = dispatcher.get_run(run.run_id)
    assert info.state is R.INTERRUPTED and info.reason == "the console stopped during the run"
    assert dispatcher.drive.state is DriveState.SWITCH_ON_DISABLED


@pytest.mark.parametrize("after_s", [0.0, 0.001, 0.005, 0.013, 0.02, 0.05, 0.1, 0.25, 0.5])
def test_a_run_ended_by_a_fault_releases_the_drive_only_once_it_reports_the_fault(
    dispatcher: Dispatcher, dwell_plan: Plan, after_s: float
) -> None:
    """The run is faulted when the fault is found; the drive is released (and, on the
    simulated clock, no longer advanced) only after its fault reaction has ended."""
    run = dispatcher.dispatch(dwell_plan)
    dispatcher.tick()  # the run has begun: the fault comes at after_s into its motion
    dispatcher.drive.inject_fault("slack_cable", after_s=dispatcher.drive.telemetry().t_s + after_s)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.get_run(run.run_id).state is R.FAULTED
    assert dispatcher.drive.state is DriveState.FAULT
