"""The Drive protocol over CANopen: the dispatcher runs missions through a CiA 402 master
and the drive twin on a virtual bus; faults arrive as EMCY frames, a lost heartbeat stops
the robot, a refused SDO write says why.

The master runs in lockstep (it sends each SYNC and waits for the twin's TPDOs), so the
dispatcher's simulated clock drives the bus as fast as the twin answers.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from app.drive import EMCY_CODES, DriveState, FaultCode, FaultKind
from app.drive.build import build_drive
from app.drive.canopen.master import CanopenDrive
from app.drive.errors import DriveBusError, DriveStateError
from app.runs import Dispatcher, RunState, RunStore
from app.settings import Settings
from cdpr_core import Mission, Plan, ProfileSpec, RobotConfig, Waypoint, plan_mission

from .canopen_link import canopen_link

R = RunState


@pytest.fixture
def drive(robot: RobotConfig) -> Iterator[CanopenDrive]:
    with canopen_link(robot) as link:
        yield link


@pytest.fixture
def store(tmp_path: Path) -> Iterator[RunStore]:
    runs = RunStore(tmp_path / "runs.sqlite3")
    yield runs
    runs.close()


@pytest.fixture
def dispatcher(drive: CanopenDrive, store: RunStore, robot: RobotConfig) -> Iterator[Dispatcher]:
    runs = Dispatcher(drive, store, robot, clock="simulated")
    yield runs
    runs.stop()


@pytest.fixture
def dwell_plan(robot: RobotConfig) -> Plan:
    mission = Mission(
        name="three tubes",
        waypoints=[
            Waypoint(x_mm=1000, y_mm=1000, dwell_s=0.5, label="tube 1"),
            Waypoint(x_mm=1500, y_mm=900, dwell_s=1.0, label="tube 7"),
            Waypoint(x_mm=600, y_mm=800, dwell_s=0.3),
        ],
        profile=ProfileSpec(kind="trapezoid", v_max_mm_s=200, a_max_mm_s2=400),
    )
    return plan_mission(mission, robot)


def _run_to_end(dispatcher: Dispatcher, max_ticks: int = 2000) -> None:
    for _ in range(max_ticks):
        if dispatcher.current_run() is None:
            return
        dispatcher.tick()
    raise AssertionError(f"the run had not ended after {max_ticks} ticks")


def test_the_drive_comes_up_operational_and_ready(drive: CanopenDrive) -> None:
    assert drive.nmt_states() == {2: "OPERATIONAL", 3: "OPERATIONAL"}
    telemetry = drive.telemetry()
    assert telemetry.state is DriveState.OPERATION_ENABLED and telemetry.homed
    assert telemetry.at_rest and telemetry.motion == "hold"
    assert telemetry.position_mm == pytest.approx((1000.0, 1000.0), abs=0.01)
    assert drive.twin is not None and drive.twin.sim.state is DriveState.OPERATION_ENABLED


def test_a_short_mission_completes_with_its_captures(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    _run_to_end(dispatcher)
    report = dispatcher.report(run.run_id)
    assert report["run"]["state"] == "completed", report["run"]["reason"]
    assert report["n_captured"] == 3 and report["max_capture_error_mm"] < 0.5
    rows = dispatcher.telemetry(run.run_id)
    mission = [r for r in rows if r["phase"] == "mission"]
    error = [np.hypot(r["x_mm"] - r["target_x_mm"], r["y_mm"] - r["target_y_mm"]) for r in mission]
    assert max(error) < 1.0  # the same tolerance as on the simulated drive
    assert dispatcher.cadence().buffer_underrun_cycles == 0


def test_a_short_move_completes_on_wall_time_with_the_sync_producer(
    robot: RobotConfig, store: RunStore
) -> None:
    """Realtime: SYNC at 4 ms from the master's own thread, the dispatcher on wall time. A
    1 s lookahead: this machine is shared, and a tick late by more than the lookahead
    starves any drive that runs on wall time (docs/drive.md, "CANopen", measured)."""
    mission = Mission(
        name="short",
        waypoints=[Waypoint(x_mm=1000, y_mm=1000), Waypoint(x_mm=1100, y_mm=1050)],
        profile=ProfileSpec(kind="trapezoid", v_max_mm_s=200, a_max_mm_s2=400),
    )
    plan = plan_mission(mission, robot)
    with canopen_link(robot, pacing="realtime") as drive:
        dispatcher = Dispatcher(drive, store, robot, clock="realtime", lookahead_s=1.0)
        dispatcher.start()
        t0 = time.monotonic()
        run = dispatcher.dispatch(plan)
        done = dispatcher.wait(run.run_id, timeout_s=30)
        wall_s = time.monotonic() - t0
        dispatcher.stop()
        assert done.state is R.COMPLETED, done.reason
        assert wall_s >= plan.duration_s  # the bus ran on wall time, not faster
        assert drive.twin is not None and drive.twin.syncs * 0.004 >= plan.duration_s


def test_build_drive_starts_the_twin_and_the_master_on_the_virtual_bus(
    robot: RobotConfig,
) -> None:
    settings = Settings(drive="canopen", can_channel="build-test", clock="simulated")
    drive = build_drive(settings, robot)
    try:
        assert isinstance(drive, CanopenDrive) and drive.twin is not None
        assert drive.nmt_states() == {2: "OPERATIONAL", 3: "OPERATIONAL"}
        drive.enable()
        assert drive.twin.sim.state is DriveState.OPERATION_ENABLED
    finally:
        drive.close()
    assert drive.twin is None  # closed with the master


def test_the_paper_mission_runs_end_to_end_over_the_virtual_bus(
    dispatcher: Dispatcher, store: RunStore, robot: RobotConfig, paper_mission: Mission
) -> None:
    """The long one (about 9 600 SYNC round trips: some 15 s)."""
    plan = plan_mission(paper_mission, robot)
    dispatcher.start()
    run = dispatcher.dispatch(plan)
    done = dispatcher.wait(run.run_id, timeout_s=300)
    dispatcher.stop()
    assert done.state is R.COMPLETED and done.progress == 1.0, done.reason
    rows = dispatcher.telemetry(run.run_id)
    mission = [r for r in rows if r["phase"] == "mission"]
    assert len(mission) == pytest.approx(plan.duration_s * 50, abs=3)
    error = [np.hypot(r["x_mm"] - r["target_x_mm"], r["y_mm"] - r["target_y_mm"]) for r in mission]
    assert max(error) < 1.0  # as test_dispatcher asks of the simulated drive
    np.testing.assert_allclose(
        store.run_record(run.run_id)["last_position_mm"], [200, 1300], atol=0.2
    )


FAULT_WORDS = {
    "following_error": "drive fault following_error: L3 following error",
    "slack_cable": "drive fault slack_cable: T",
    "overload": "drive fault overload: T",
    "sensor_dropout": "drive fault sensor_mismatch: string pot L1",
    "sensor_jump": "drive fault sensor_mismatch: string pot L4",
    "stalled_feeder": "drive quick stop: setpoint stream lost",
    "power_loss": "drive fault power_loss: the DC link voltage collapsed",
}


@pytest.mark.parametrize("kind", [k.value for k in FaultKind])
def test_each_injected_fault_arrives_as_an_emcy_frame_and_ends_the_run_in_its_words(
    dispatcher: Dispatcher, drive: CanopenDrive, dwell_plan: Plan, kind: str
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    segment = dwell_plan.segments[1]
    injector = drive.fault_injector
    assert injector is drive.twin  # the twin injects into the simulator behind the bus
    injector.inject_fault(kind, after_s=float(dwell_plan.t_s[segment.first_sample]) + 1.0)
    _run_to_end(dispatcher)
    info = dispatcher.get_run(run.run_id)
    assert info.state is R.FAULTED
    assert info.reason is not None and info.reason.startswith(FAULT_WORDS[kind]), info.reason
    code = (
        FaultCode.SETPOINT_STREAM_LOST if kind == "stalled_feeder" else drive.telemetry().fault.code
    )  # type: ignore[union-attr]
    frames = [e.code for node in drive.nodes for e in node.emcy.log]
    assert EMCY_CODES[code] in frames  # it came over the bus, not through Python
    report = dispatcher.report(run.run_id)
    assert [f["code"] for f in report["faults"]] == [str(code)]
    assert report["faults"][0]["emcy_code"] == f"0x{EMCY_CODES[code]:04X}"
    assert report["n_captured"] == 2
    expected = DriveState.QUICK_STOP_ACTIVE if kind == "stalled_feeder" else DriveState.FAULT
    assert drive.telemetry().state is expected and drive.telemetry().at_rest


def test_a_fault_is_reset_over_the_bus_and_the_next_run_completes(
    dispatcher: Dispatcher, drive: CanopenDrive, dwell_plan: Plan
) -> None:
    assert drive.twin is not None
    drive.twin.inject_fault("overload")
    drive.sync(100)
    assert drive.state is DriveState.FAULT and drive.telemetry().fault is not None
    dispatcher.fault_reset()
    assert drive.state is DriveState.SWITCH_ON_DISABLED and drive.telemetry().fault is None
    dispatcher.enable()
    run = dispatcher.dispatch(dwell_plan, move_to_start=True)
    _run_to_end(dispatcher)
    assert dispatcher.get_run(run.run_id).state is R.COMPLETED


def _wait_for_loss(dispatcher: Dispatcher, timeout_s: float = 5.0) -> None:
    end = time.monotonic() + timeout_s
    while dispatcher.current_run() is not None and time.monotonic() < end:
        dispatcher.tick()
    assert dispatcher.current_run() is None


def test_losing_the_twins_heartbeat_quick_stops_and_faults_the_run_in_words(
    dispatcher: Dispatcher, drive: CanopenDrive, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    for _ in range(5):
        dispatcher.tick()
    assert drive.twin is not None
    for node in drive.twin.nodes:  # the heartbeat producer stops; the drive still listens
        node.nmt.stop_heartbeat()
    _wait_for_loss(dispatcher)
    info = dispatcher.get_run(run.run_id)
    assert info.state is R.FAULTED and info.reason is not None
    assert re.match(
        r"drive fault link_lost: heartbeat of node [23] \(L[23] winch\) lost", info.reason
    )
    assert "consumer time of 0.5 s; quick stop sent" in info.reason
    end = time.monotonic() + 2.0  # the frame is on its way to the twin's thread
    while drive.twin.sim.state is not DriveState.QUICK_STOP_ACTIVE and time.monotonic() < end:
        time.sleep(0.01)
    assert drive.twin.sim.state is DriveState.QUICK_STOP_ACTIVE  # the quick stop got there
    with pytest.raises(DriveStateError, match="no fault reset until its heartbeat returns"):
        drive.fault_reset()
    for node in drive.twin.nodes:  # the drive is back: the link recovers with a fault reset
        node.nmt.start_heartbeat(100)
    drive.nodes[0].nmt.wait_for_heartbeat(2.0)
    drive.nodes[1].nmt.wait_for_heartbeat(2.0)
    dispatcher.fault_reset()
    assert drive.state is DriveState.SWITCH_ON_DISABLED and drive.telemetry().fault is None
    dispatcher.enable()
    assert drive.telemetry().state is DriveState.OPERATION_ENABLED


def test_a_twin_gone_silent_ends_the_run_faulted(
    dispatcher: Dispatcher, drive: CanopenDrive, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    for _ in range(5):
        dispatcher.tick()
    assert drive.twin is not None
    drive.twin.silence()
    _wait_for_loss(dispatcher)
    info = dispatcher.get_run(run.run_id)
    assert info.state is R.FAULTED and "heartbeat of node" in (info.reason or "")
    assert drive.telemetry().state is DriveState.FAULT


def test_a_refused_sdo_write_is_shown_with_its_abort_code_in_words(drive: CanopenDrive) -> None:
    here = np.asarray(drive.telemetry().setpoint_mm)
    drive.stream_setpoints(np.linspace(here, here + [20.0, 0.0], 400))
    drive.sync(40)  # moving: the drive refuses a new configuration
    with pytest.raises(DriveBusError) as refused:
        drive.configure(1000.0, 500.0)
    words = refused.value.detail
    assert refused.value.fields == {"abort_code": "0x08000022", "node_id": 2}
    assert words.startswith(
        "node 2 (L2 winch) refused quick stop deceleration (0x6085:00 = 500000)"
    )
    assert (
        "SDO abort 0x08000022 (data cannot be transferred or stored to the application because "
        "of the present device state): the drive is moving: configure it when it is at rest"
    ) in words
    with pytest.raises(DriveBusError, match=r"SDO abort 0x06010002 \(attempt to write a read only"):
        drive._write(0, 0x6041, 0, 0, "statusword")
