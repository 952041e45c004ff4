"""The dispatcher's cadence figures: ticks during runs, cycles run on a dry setpoint buffer,
the worst lateness of a realtime tick behind the wall clock, and what a drive running on
wall time would have run dry."""

from __future__ import annotations

import json
import time
from typing import Any

import pytest

from app.api.drive_models import TelemetryFrame
from app.drive import SimulatedDrive
from app.link.wall_clock import WallClockStarvation
from app.runs import Dispatcher, RunState, RunStore
from cdpr_core import Plan, RobotConfig

from .conftest import tick_until

R = RunState


def _idle(dispatcher: Dispatcher) -> bool:
    return dispatcher.current_run() is None


def test_a_run_fed_in_time_never_runs_dry(dispatcher: Dispatcher, dwell_plan: Plan) -> None:
    assert dispatcher.cadence().run_ticks == 0
    run = dispatcher.dispatch(dwell_plan)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.get_run(run.run_id).state is R.COMPLETED
    cadence = dispatcher.cadence()
    assert cadence.run_ticks >= dwell_plan.duration_s / dispatcher.tick_s
    assert cadence.buffer_underrun_cycles == 0
    assert cadence.max_tick_lag_s == 0.0  # a simulated clock has no wall-clock slots
    snap = dispatcher.snapshot()
    assert snap.cadence == cadence
    json.loads(TelemetryFrame.of(snap).model_dump_json())  # JSON at the socket


def test_a_stalled_feeder_counts_every_cycle_run_dry(
    dispatcher: Dispatcher, drive: SimulatedDrive, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    for _ in range(10):
        dispatcher.tick()
    drive.inject_fault("stalled_feeder")  # setpoints sent from now on are lost
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.get_run(run.run_id).state is R.FAULTED  # setpoint stream lost
    timeout_cycles = round(drive.config.stream_timeout_s * drive.control_rate_hz)
    # The lookahead drains first, then the drive continues along the path for the stream
    # timeout and stops: each of those cycles is one run dry.
    assert dispatcher.cadence().buffer_underrun_cycles == timeout_cycles


def test_a_late_realtime_tick_is_the_worst_lag(
    drive: SimulatedDrive, store: RunStore, robot: RobotConfig, dwell_plan: Plan
) -> None:
    dispatcher = Dispatcher(drive, store, robot, clock="realtime")
    real_sync = drive.sync
    calls = {"n": 0}

    def slow_once(cycles: int) -> Any:
        calls["n"] += 1
        if calls["n"] == 5:
            time.sleep(0.15)  # one tick takes 150 ms: the next starts about 130 ms late
        return real_sync(cycles)

    drive.sync = slow_once  # type: ignore[method-assign]
    dispatcher.dispatch(dwell_plan)
    dispatcher.start()
    try:
        deadline = time.monotonic() + 5.0
        while dispatcher.cadence().run_ticks < 20 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        dispatcher.stop()
    cadence = dispatcher.cadence()
    assert cadence.run_ticks >= 20
    assert 0.125 <= cadence.max_tick_lag_s < 1.0  # at least 150 ms - 20 ms late
    assert cadence.max_tick_lag_s > cadence.lookahead_s  # a drive on wall time would starve
    assert cadence.buffer_underrun_cycles == 0  # the simulator waits for the loop
    # ...but a drive on wall time would have: the slow tick came after the buffer ran out.
    assert cadence.wall_clock_underrun_ticks >= 1 and cadence.wall_clock_starved_s > 0


def test_wall_clock_starvation_counts_a_feed_later_than_the_buffered_setpoints() -> None:
    watch = WallClockStarvation()
    watch.fed(0.0, 0.12)
    watch.fed(0.02, 0.12)  # on time: 0.02 s passed, 0.12 s were buffered
    assert (watch.underrun_ticks, watch.starved_s) == (0, 0.0)
    watch.fed(0.30, 0.12)  # 0.28 s after a feed that left 0.12 s: dry for 0.16 s
    assert watch.underrun_ticks == 1 and watch.starved_s == pytest.approx(0.16)
    watch.fed(0.32, None)  # the stream ended (or paused): nothing left to starve
    watch.fed(5.0, 0.12)
    assert watch.underrun_ticks == 1 and watch.starved_s == pytest.approx(0.16)


class _WallClock:
    """A wall clock the test moves by hand."""

    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s


def test_a_late_realtime_tick_counts_what_a_wall_clock_drive_would_have_run_dry(
    drive: SimulatedDrive, store: RunStore, robot: RobotConfig, dwell_plan: Plan
) -> None:
    wall = _WallClock()
    # The loop's thread is not started: the test ticks, and moves the wall clock between.
    dispatcher = Dispatcher(drive, store, robot, clock="realtime", wall_clock=wall)
    dispatcher.dispatch(dwell_plan)
    for _ in range(20):
        dispatcher.tick()
        wall.now_s += dispatcher.tick_s  # on time
    assert dispatcher.cadence().wall_clock_underrun_ticks == 0
    rate = drive.telemetry().control_rate_hz
    buffered_s = drive.telemetry().buffered_setpoints / rate
    fed_s = buffered_s + dispatcher.tick_s  # what the last feed left, before its sync ran
    wall.now_s += 0.3 - dispatcher.tick_s  # the next tick starts 0.3 s after the last feed
    dispatcher.tick()
    cadence = dispatcher.cadence()
    assert cadence.wall_clock_underrun_ticks == 1
    assert cadence.wall_clock_starved_s == pytest.approx(0.3 - fed_s)
    assert cadence.buffer_underrun_cycles == 0  # the simulator waited for the loop
    json.loads(TelemetryFrame.of(dispatcher.snapshot()).model_dump_json())


def test_a_simulated_clock_never_counts_wall_clock_starvation(
    drive: SimulatedDrive, store: RunStore, robot: RobotConfig, dwell_plan: Plan
) -> None:
    wall = _WallClock()
    dispatcher = Dispatcher(drive, store, robot, clock="simulated", wall_clock=wall)
    dispatcher.dispatch(dwell_plan)
    for _ in range(20):
        dispatcher.tick()
        wall.now_s += 5.0  # simulated time owes nothing to the wall clock
    cadence = dispatcher.cadence()
    assert cadence.wall_clock_underrun_ticks == 0 and cadence.wall_clock_starved_s == 0.0


def test_the_idle_time_between_two_runs_starves_nothing(
    drive: SimulatedDrive, store: RunStore, robot: RobotConfig, dwell_plan: Plan
) -> None:
    wall = _WallClock()
    dispatcher = Dispatcher(drive, store, robot, clock="realtime", wall_clock=wall)
    first = dispatcher.dispatch(dwell_plan)
    for _ in range(20):
        dispatcher.tick()
        wall.now_s += dispatcher.tick_s
    drive.inject_fault("power_loss")  # ends the run in the tick its stream was still open
    while dispatcher.current_run() is not None:
        dispatcher.tick()
        wall.now_s += dispatcher.tick_s
    assert dispatcher.get_run(first.run_id).state is R.FAULTED
    dispatcher.fault_reset()
    dispatcher.enable()
    dispatcher.home()
    wall.now_s += 100.0  # the operator takes a while before the next run
    dispatcher.dispatch(dwell_plan)
    for _ in range(20):
        dispatcher.tick()
        wall.now_s += dispatcher.tick_s
    assert dispatcher.cadence().wall_clock_underrun_ticks == 0
