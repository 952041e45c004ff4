"""The dispatcher's cadence figures: ticks during runs, cycles run on a dry setpoint buffer,
and the worst lateness of a realtime tick behind the wall clock."""

from __future__ import annotations

import json
import time
from typing import Any

from app.drive import SimulatedDrive
from app.runs import Dispatcher, RunState, RunStore
from cdpr_core import Plan, RobotConfig

from .conftest import tick_until

R = RunState


def _idle(dispatcher: Dispatcher) -> bool:
    return dispatcher.current_run() is None


def test_a_run_fed_in_time_never_runs_dry(dispatcher: Dispatcher, dwell_plan: Plan) -> None:
    assert dispatcher.cadence()["run_ticks"] == 0
    run = dispatcher.dispatch(dwell_plan)
    tick_until(dispatcher, lambda: _idle(dispatcher))
    assert dispatcher.get_run(run.run_id).state is R.COMPLETED
    cadence = dispatcher.cadence()
    assert cadence["run_ticks"] >= dwell_plan.duration_s / dispatcher.tick_s
    assert cadence["buffer_underrun_cycles"] == 0
    assert cadence["max_tick_lag_s"] == 0.0  # a simulated clock has no wall-clock slots
    snap = dispatcher.snapshot()
    assert snap["cadence"] == cadence
    json.dumps(snap)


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
    assert dispatcher.cadence()["buffer_underrun_cycles"] == timeout_cycles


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
        while dispatcher.cadence()["run_ticks"] < 20 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        dispatcher.stop()
    cadence = dispatcher.cadence()
    assert cadence["run_ticks"] >= 20
    assert 0.125 <= cadence["max_tick_lag_s"] < 1.0  # at least 150 ms - 20 ms late
    assert cadence["max_tick_lag_s"] > cadence["lookahead_s"]  # a drive on wall time would starve
    assert cadence["buffer_underrun_cycles"] == 0  # the simulator waits for the loop
