"""The drive link process (app/link/): a run over it records what a run in the console's
own thread does; its death or its silence interrupts the run in words and a new link
takes over; a bad drive setting stops it before anything starts."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Iterator
from functools import partial
from pathlib import Path
from typing import Any

import pytest

from app.drive import DriveState, SimulatedDrive
from app.drive.build import build_drive
from app.drive.canopen.errors import CanopenConfigError
from app.drive.errors import DriveLinkLostError
from app.errors import ConflictError
from app.link.process_link import ProcessLink
from app.main import build_services
from app.runs import Dispatcher, RunState, RunStore
from cdpr_core import Mission, Plan, ProfileSpec, RobotConfig, Waypoint, plan_mission
from tests.app.runs.conftest import tick_until
from tests.support.settings import console_settings


@pytest.fixture
def short_plan(robot: RobotConfig) -> Plan:
    mission = Mission(
        name="two tubes",
        waypoints=[
            Waypoint(x_mm=1000, y_mm=1000),
            Waypoint(x_mm=1400, y_mm=900, dwell_s=0.3, label="tube 7"),
        ],
        profile=ProfileSpec(kind="trapezoid", v_max_mm_s=200, a_max_mm_s2=400),
    )
    return plan_mission(mission, robot)


def _linked(robot: RobotConfig, store: RunStore, *, paced: bool) -> Dispatcher:
    tick_s = 0.02 if paced else 0.2
    link = ProcessLink(partial(SimulatedDrive, robot), tick_s, 0.1, paced=paced)
    clock = "realtime" if paced else "simulated"
    return Dispatcher(link.drive, store, robot, clock=clock, link=link)


@pytest.fixture
def stores(tmp_path: Path) -> Iterator[list[RunStore]]:
    made = [RunStore(tmp_path / f"runs{i}.sqlite3") for i in range(2)]
    yield made
    for store in made:
        store.close()


def _run_to_the_end(dispatcher: Dispatcher, plan: Plan) -> tuple[str, list[Any], list[str]]:
    dispatcher.enable()
    dispatcher.home()
    run = dispatcher.dispatch(plan)
    tick_until(dispatcher, lambda: dispatcher.current_run() is None)
    info = dispatcher.get_run(run.run_id)
    rows = [tuple(row.values()) for row in dispatcher.telemetry(run.run_id)]
    events = [event["message"] for event in dispatcher.events(run.run_id)]
    return f"{info.state}: {info.reason}", rows, events


def test_a_lockstep_run_over_the_link_process_records_what_the_thread_link_does(
    robot: RobotConfig, paper_mission: Mission, stores: list[RunStore]
) -> None:
    here = Dispatcher(SimulatedDrive(robot), stores[0], robot, clock="simulated")
    there = _linked(robot, stores[1], paced=False)
    try:
        plan = plan_mission(paper_mission, robot)
        local = _run_to_the_end(here, plan)
        linked = _run_to_the_end(there, plan)
        assert there.link.info().runs_in == "process" and there.link.info().pid != os.getpid()
    finally:
        here.stop()
        there.stop()
        there.link.close()
    assert local[0].startswith("completed: completed: final position error")
    assert linked[0] == local[0]
    assert len(linked[1]) > 100 and linked[1] == local[1]  # every telemetry row, to the bit
    assert linked[2] == local[2]  # the same events, in the same words
    assert there.cadence().buffer_underrun_cycles == 0


def test_killing_the_link_process_interrupts_the_run_and_a_new_link_runs_the_next(
    robot: RobotConfig, short_plan: Plan, stores: list[RunStore]
) -> None:
    dispatcher = _linked(robot, stores[0], paced=True)
    dispatcher.start()
    try:
        dispatcher.enable()
        dispatcher.home()
        run = dispatcher.dispatch(short_plan)
        deadline = time.monotonic() + 10
        while dispatcher.get_run(run.run_id).progress < 0.2 and time.monotonic() < deadline:
            time.sleep(0.02)
        first = dispatcher.link.info()
        assert first.pid is not None
        os.kill(first.pid, signal.SIGKILL)
        ended = dispatcher.wait(run.run_id, timeout_s=10)
        assert ended.state is RunState.INTERRUPTED
        assert ended.reason is not None
        assert "the drive link was lost" in ended.reason and "exit code -9" in ended.reason
        deadline = time.monotonic() + 30
        while dispatcher.link.info().starts < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        second = dispatcher.link.info()
        assert second.starts == 2 and second.pid != first.pid and second.lost is None
        # The new link's drive starts afresh, as after any restart: disabled, not homed.
        assert dispatcher.drive.telemetry().state is DriveState.SWITCH_ON_DISABLED
        dispatcher.enable()
        dispatcher.home()
        again = dispatcher.dispatch(short_plan)
        assert dispatcher.wait(again.run_id, timeout_s=30).state is RunState.COMPLETED
        assert dispatcher.cadence().buffer_underrun_cycles == 0
    finally:
        dispatcher.stop()
        dispatcher.link.close()


def test_a_link_that_stops_answering_is_stopped_in_words_and_restarted(
    robot: RobotConfig, stores: list[RunStore]
) -> None:
    link = ProcessLink(partial(SimulatedDrive, robot), 0.2, 0.1, paced=False)
    try:
        link.reply_timeout_s = 0.5
        pid = link.info().pid
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)  # alive, but answers nothing
        with pytest.raises(DriveLinkLostError, match="did not answer enable within 0.5 s"):
            link.drive.enable()
        deadline = time.monotonic() + 10
        while link.info().lost is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert link.info().lost is not None  # killed, and seen dead
        with pytest.raises(DriveLinkLostError, match="stopped"):
            link.drive.home()  # refused at once while it is down
        link.restart()
        link.drive.enable()
        assert link.drive.telemetry().state is DriveState.OPERATION_ENABLED
        assert link.info().starts == 2
    finally:
        link.close()
    assert not link.process.is_alive()


def _links_alive() -> list[str]:
    return [p.name for p in multiprocessing.active_children() if p.name == "cdpr-drive-link"]


@pytest.mark.parametrize(
    ("setting", "words"),
    [
        ({"can_node_ids": (2, 200)}, "node id"),
        ({"can_interface": "no_such_bus"}, "no_such_bus"),
        ({"can_cycle_period_ms": 0.5}, "bus"),
    ],
)
def test_a_bad_drive_setting_is_refused_by_the_link_process_before_anything_starts(
    tmp_path: Path, setting: dict[str, Any], words: str
) -> None:
    settings = console_settings(tmp_path, drive_link="process", drive="canopen", **setting)
    with pytest.raises(CanopenConfigError, match=words):
        build_services(settings)
    assert _links_alive() == []  # the link ended with its refusal: nothing half-started
    assert not (settings.data_dir / "runs.sqlite3").exists()  # built after the drive


def test_a_run_over_canopen_in_the_link_process_completes(
    tmp_path: Path, robot: RobotConfig, short_plan: Plan, stores: list[RunStore]
) -> None:
    """The master, its twin and the virtual bus live in the link process (lockstep)."""
    settings = console_settings(
        tmp_path, drive="canopen", can_channel=f"link-test-{os.getpid()}-{time.monotonic_ns()}"
    )
    link = ProcessLink(partial(build_drive, settings, robot), 0.2, 0.1, paced=False)
    dispatcher = Dispatcher(link.drive, stores[0], robot, clock="simulated", link=link)
    try:
        backend = link.drive.backend()
        assert backend.kind == "canopen" and backend.twin
        assert [n.nmt_state for n in backend.nodes] == ["OPERATIONAL", "OPERATIONAL"]
        state, rows, _ = _run_to_the_end(dispatcher, short_plan)
    finally:
        dispatcher.stop()
        link.close()
    assert state.startswith("completed: completed: final position error 0.0"), state
    assert len(rows) > 50


def test_while_the_link_is_down_a_dispatch_stores_nothing_and_an_estop_still_latches(
    robot: RobotConfig, short_plan: Plan, stores: list[RunStore]
) -> None:
    dispatcher = _linked(robot, stores[0], paced=False)  # lockstep: the test ticks
    try:
        dispatcher.enable()
        dispatcher.home()
        pid = dispatcher.link.info().pid
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 10
        while dispatcher.link.info().lost is None and time.monotonic() < deadline:
            time.sleep(0.02)
        with pytest.raises(DriveLinkLostError, match="exit code -9"):
            dispatcher.dispatch(short_plan)  # the telemetry it last had says ready
        assert stores[0].list_runs() == []  # no run left queued for a drive that is gone
        with pytest.raises(DriveLinkLostError):
            dispatcher.emergency_stop()
        assert dispatcher.estop_latched_at is not None  # latched all the same
        dispatcher.tick()  # the dispatcher sees the lost link and starts a new one
        assert dispatcher.link.info().starts == 2
        with pytest.raises(ConflictError, match="still latched"):
            dispatcher.enable()
        dispatcher.fault_reset()
        dispatcher.enable()
        dispatcher.home()
        run = dispatcher.dispatch(short_plan)
        tick_until(dispatcher, lambda: dispatcher.current_run() is None)
        assert dispatcher.get_run(run.run_id).state is RunState.COMPLETED
    finally:
        dispatcher.stop()
        dispatcher.link.close()


def test_chunks_a_paced_link_made_before_a_run_started_are_not_the_runs(
    robot: RobotConfig, short_plan: Plan, stores: list[RunStore]
) -> None:
    """A web process that reads late finds a paced link's chunks queued up; those made
    before the run's stream opened hold nothing of the run (their rows would count from
    the wrong zero)."""
    dispatcher = _linked(robot, stores[0], paced=True)
    dispatcher.start()
    try:
        dispatcher.enable()
        dispatcher.home()
        with dispatcher._lock:  # the loop waits here with a chunk in hand; more pile up
            time.sleep(0.3)
            run = dispatcher.dispatch(short_plan)
            time.sleep(0.3)  # chunks made after the dispatch, before the run's start
        assert dispatcher.wait(run.run_id, timeout_s=30).state is RunState.COMPLETED
        t_s = [row["t_s"] for row in dispatcher.telemetry(run.run_id)]
        assert len(t_s) > 50
        assert min(t_s) >= 0.0 and t_s == sorted(t_s)  # in the order written, from zero
    finally:
        dispatcher.stop()
        dispatcher.link.close()
