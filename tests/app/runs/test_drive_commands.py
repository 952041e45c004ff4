"""The drive's commands through the dispatcher: enable and home refused while a run holds
the drive, disable ending a run as an abort does, drive events kept to the run they belong
to, and a pause while the run settles at its end."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from app.drive import DriveState, DriveTrace, SimulatedDrive
from app.errors import ConflictError
from app.runs import Dispatcher, RunState, RunStore
from app.runs.dispatcher import DISABLED_DURING_RUN
from cdpr_core import Plan, RobotConfig

from .conftest import drive_time_s, tick_until

R = RunState


def _idle(dispatcher: Dispatcher) -> bool:
    return dispatcher.current_run() is None


def _drive_events(dispatcher: Dispatcher, run_id: str) -> list[str]:
    return [
        e["data"]["drive_event"] for e in dispatcher.events(run_id) if "drive_event" in e["data"]
    ]


def _on_segment_2(dispatcher: Dispatcher, plan: Plan) -> None:
    segment = plan.segments[1]
    mid = plan.t_s[segment.first_sample] + segment.duration_s / 2
    tick_until(dispatcher, lambda: drive_time_s(dispatcher) >= mid)


def test_home_and_enable_are_refused_while_a_run_is_queued_running_or_paused(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    for state in ("queued", "running", "paused"):
        if state == "running":
            _on_segment_2(dispatcher, dwell_plan)
        if state == "paused":
            dispatcher.pause(run.run_id)
            tick_until(dispatcher, lambda: dispatcher.drive.telemetry().at_rest)
        where = dispatcher.drive.telemetry().reference_position_mm
        with pytest.raises(ConflictError) as caught:
            dispatcher.home()
        assert caught.value.detail == (
            f"run {run.run_id} is {state}: the drive cannot be homed during a run (homing "
            "redefines the position the run follows); wait for the run to end, or abort it"
        )
        assert caught.value.extra == {"run_id": run.run_id}
        with pytest.raises(ConflictError, match=f"is {state}: the drive cannot be enabled during"):
            dispatcher.enable()
        assert dispatcher.drive.telemetry().reference_position_mm == where  # nothing moved
    dispatcher.resume(run.run_id)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    done = dispatcher.get_run(run.run_id)
    assert done.state is R.COMPLETED and dispatcher.report(run.run_id)["n_captured"] == 3
    dispatcher.home()  # free again once the run has ended
    dispatcher.enable()


def test_home_and_enable_are_refused_while_an_ended_run_is_coming_to_rest(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    _on_segment_2(dispatcher, dwell_plan)
    dispatcher.abort(run.run_id)
    dispatcher.tick()
    assert dispatcher.current_run() is not None  # still decelerating
    with pytest.raises(ConflictError, match=r"has ended \(aborted\) but is still bringing the"):
        dispatcher.home()
    tick_until(dispatcher, lambda: _idle(dispatcher))
    dispatcher.enable()  # the abort disabled the drive; enabling it now is the operator's call
    dispatcher.home()
    assert dispatcher.drive.telemetry().homed


def test_disable_during_a_run_ends_it_as_an_abort_and_leaves_the_drive_disabled(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    _on_segment_2(dispatcher, dwell_plan)
    start = np.array(dispatcher.drive.telemetry().reference_position_mm)
    dispatcher.disable()
    info = dispatcher.get_run(run.run_id)
    assert info.state is R.ABORTED and info.reason == DISABLED_DURING_RUN
    assert dispatcher.drive.state is DriveState.QUICK_STOP_ACTIVE  # stopping along the path
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.drive.state is DriveState.SWITCH_ON_DISABLED
    rest = np.array(dispatcher.drive.telemetry().reference_position_mm)
    speed = dwell_plan.segments[1].peak_speed_mm_s
    assert np.linalg.norm(rest - start) <= speed**2 / (2 * 400.0) + 0.5  # the mission's a_max
    messages = [e["message"] for e in dispatcher.events(run.run_id)]
    assert DISABLED_DURING_RUN in messages and messages[-1] == "at rest: drive disabled"


def test_disable_of_a_queued_run_ends_it_and_disables_at_once(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    dispatcher.disable()
    info = dispatcher.get_run(run.run_id)
    assert info.state is R.ABORTED
    assert info.reason == f"{DISABLED_DURING_RUN} before it started"
    assert _idle(dispatcher) and dispatcher.drive.state is DriveState.SWITCH_ON_DISABLED


def test_drive_events_before_the_dispatch_are_not_recorded_in_the_run(
    store: RunStore, robot: RobotConfig, dwell_plan: Plan
) -> None:
    dispatcher = Dispatcher(SimulatedDrive(robot), store, robot, clock="simulated")
    dispatcher.enable()
    dispatcher.home()
    run = dispatcher.dispatch(dwell_plan)
    _on_segment_2(dispatcher, dwell_plan)
    dispatcher.pause(run.run_id)  # the drive's halt is the run's own drive event
    dispatcher.resume(run.run_id)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.get_run(run.run_id).state is R.COMPLETED
    kinds = _drive_events(dispatcher, run.run_id)
    assert "homed" not in kinds and "state" not in kinds  # no enable transitions, no homing
    assert "stop" in kinds


class _DispatchDuringSync(SimulatedDrive):
    """A simulated drive that runs ``then`` once, after the cycles of its next sync (as
    another thread's dispatch could, while the loop waits for the drive)."""

    then: Callable[[], object] | None = None

    def sync(self, cycles: int) -> DriveTrace:
        trace = super().sync(cycles)
        then, self.then = self.then, None
        if then is not None:
            then()
        return trace


def test_a_dispatch_during_the_loops_sync_owns_none_of_that_sync(
    store: RunStore, robot: RobotConfig, dwell_plan: Plan
) -> None:
    drive = _DispatchDuringSync(robot)
    dispatcher = Dispatcher(drive, store, robot, clock="simulated")
    dispatcher.enable()
    dispatcher.home()
    for _ in range(10):  # two seconds of drive time at rest, before the run
        dispatcher.tick()
    dispatcher.home()  # reported by the next sync, which the dispatch then interrupts
    queued: list[str] = []
    drive.then = lambda: queued.append(dispatcher.dispatch(dwell_plan).run_id)
    dispatcher.tick()
    tick_until(dispatcher, lambda: _idle(dispatcher))
    (run_id,) = queued
    assert dispatcher.get_run(run_id).state is R.COMPLETED
    assert "homed" not in _drive_events(dispatcher, run_id)
    t_s = [row["t_s"] for row in dispatcher.telemetry(run_id)]
    assert 0.0 <= t_s[0] < dispatcher.tick_s  # no samples from before the run
    assert t_s == sorted(t_s)


def test_pause_and_resume_while_the_run_settles_at_the_end_complete_it(
    drive: SimulatedDrive, store: RunStore, robot: RobotConfig, dwell_plan: Plan
) -> None:
    # settle_mm=0: the run never counts as settled, so it waits the whole settle window
    # (settle_timeout_s) after its last setpoint: a pause lands there deterministically.
    dispatcher = Dispatcher(drive, store, robot, clock="simulated", settle_mm=0.0)
    run = dispatcher.dispatch(dwell_plan)

    def settling() -> bool:
        info = dispatcher.current_run()
        assert info is not None and info.state in (R.QUEUED, R.RUNNING)
        return info.progress == 1.0

    tick_until(dispatcher, settling)
    dispatcher.pause(run.run_id)
    for _ in range(5):  # a second paused
        dispatcher.tick()
    dispatcher.resume(run.run_id)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    done = dispatcher.get_run(run.run_id)
    assert done.state is R.COMPLETED, done.reason
    assert done.reason is not None and done.reason.startswith("completed: final position error")
    assert dispatcher.report(run.run_id)["n_captured"] == 3
    dispatcher.stop()


def test_disable_while_an_ended_run_comes_to_rest_disables_it_at_rest(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    _on_segment_2(dispatcher, dwell_plan)
    dispatcher.drive.inject_fault("stalled_feeder")  # the run ends faulted, then releases
    tick_until(dispatcher, lambda: dispatcher.get_run(run.run_id).state is R.FAULTED)
    assert dispatcher.current_run() is not None  # still coming to rest
    dispatcher.disable()
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.drive.state is DriveState.SWITCH_ON_DISABLED
    messages = [e["message"] for e in dispatcher.events(run.run_id)]
    assert "drive disable (the run had already ended): at rest" in messages
    assert messages[-1] == "at rest: drive disabled"
