"""Every injectable fault at the start, middle and end of a long segment: the motion stops
within the stopping distance, the run ends faulted and says why, the drive reports it, and
the recovery the drive asks for makes the next run complete.

The cases and what is measured are in ``faultcases.py``; docs/fault_matrix.md has the table
(``.venv/bin/python bench/fault_matrix.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from app.drive import EMCY_CODES, DriveState, FaultCode, FaultKind, SimulatedDrive
from app.drive.faults import REACTIONS
from app.runs import Dispatcher, RunState, RunStore
from cdpr_core import Plan, RobotConfig

from .faultcases import (
    KINDS,
    MAX_TICKS,
    TOLERANCE_MM,
    WHEN,
    FaultOutcome,
    LinkKind,
    all_cases,
    paper_setup,
    run_case,
    target_sample,
)

S = DriveState
CODES = {
    "following_error": FaultCode.FOLLOWING_ERROR,
    "slack_cable": FaultCode.SLACK_CABLE,
    "overload": FaultCode.OVERLOAD,
    "sensor_dropout": FaultCode.SENSOR_MISMATCH,
    "sensor_jump": FaultCode.SENSOR_MISMATCH,
    "stalled_feeder": FaultCode.SETPOINT_STREAM_LOST,
    "power_loss": FaultCode.POWER_LOSS,
}
WORDS = {
    "following_error": "L3 following error",
    "slack_cable": "the cable is going slack",
    "overload": "the platform is snagged or overloaded",
    "sensor_dropout": "string pot L1 reads 0.0 mm",
    "sensor_jump": "string pot L4 reads",
    "stalled_feeder": "setpoint stream lost: no setpoint for 100 ms",
    "power_loss": "the DC link voltage collapsed",
}


Setup = tuple[RobotConfig, Plan, Plan]


@pytest.fixture(scope="module")
def setup() -> Setup:
    """The robot, the paper's plan and its approach leg, planned once for the module."""
    return paper_setup()


def test_the_matrix_covers_every_injectable_fault() -> None:
    assert set(KINDS) == {k.value for k in FaultKind} == set(CODES)
    assert len(all_cases()) == 21


@pytest.mark.parametrize("link", ["thread", "process"])
@pytest.mark.parametrize(("kind", "when"), all_cases())
def test_a_fault_stops_the_run_within_the_stopping_distance_and_recovers(
    setup: Setup, kind: str, when: str, link: LinkKind
) -> None:
    """On either link: the drive's cycle in this thread, or in the link process."""
    out = run_case(kind, when, setup, link)
    # The cause struck where it was aimed (the platform lags its plan by the servo lag).
    assert out.strike_offset_mm < 1.0
    assert out.speed_at_fault_mm_s > (150.0 if when == "middle" else 40.0)

    # Detected within the drive's own window, measured from the trace.
    assert out.detection_s <= out.detection_bound_s
    # Stopped within v^2 / (2 a) plus the detection allowance.
    assert out.stopping_mm <= out.allowed_mm
    _assert_designed_reaction(out)

    # The drive is at rest and reports the fault: code, EMCY code, message in words.
    assert out.drive_at_rest
    code = CODES[kind]
    assert out.fault_code == str(code)
    assert out.emcy_code == f"0x{EMCY_CODES[code]:04X}"
    assert out.fault_message is not None and WORDS[kind] in out.fault_message

    # The run ended faulted, with the drive's words as its reason and in its events.
    assert out.run_state is RunState.FAULTED
    if kind == "stalled_feeder":
        assert out.drive_state is S.QUICK_STOP_ACTIVE
        assert out.run_reason == f"drive quick stop: {out.fault_message}"
    else:
        assert out.drive_state is S.FAULT
        assert out.run_reason == f"drive fault {code}: {out.fault_message}"
    faults = [e for e in out.events if e["kind"] == "fault"]
    assert [e["data"]["fault"]["code"] for e in faults] == [str(code)]
    assert WORDS[kind] in faults[0]["message"]
    states = [e["data"]["state"] for e in out.events if e["kind"] == "state"]
    assert states == ["queued", "running", "faulted"]
    messages = [e["message"] for e in out.events]
    if kind == "stalled_feeder":  # the drive's reaction, to rest, is in the run's record
        assert messages[-2:] == [
            "at rest after the stop (quick_stop_active), holding",
            "at rest: the drive is free for the next run",
        ]
    else:
        assert "fault_reaction_active -> fault: fault reaction done, power off, brakes on" in (
            messages
        )

    # Recovery: what the drive asks for, then the same plan runs to its end.
    _assert_designed_recovery(out)
    assert out.recovery.ok, out.recovery.run_reason


def _assert_designed_reaction(out: FaultOutcome) -> None:
    """Brake reactions stop the drums at once; ramps stop along the path at the run's
    deceleration. An overload is detected as a ramp fault, but the tension leaves the
    motors no torque to slow down with, so the drive brakes instead (the fault reaction
    event says so)."""
    code = CODES[out.kind]
    messages = [e["message"] for e in out.events]
    brakes = REACTIONS[code] == "brake" or out.kind == "overload"
    if brakes:
        assert out.braking_mm <= TOLERANCE_MM
    else:
        assert out.braking_mm <= out.braking_allowed_mm
        assert out.braking_mm >= 0.9 * out.speed_at_reaction_mm_s**2 / (2 * out.decel_mm_s2)
    if out.kind == "overload":
        assert any(
            m.startswith("fault reaction: T") and "the brakes hold the drums at once" in m
            for m in messages
        )


def _assert_designed_recovery(out: FaultOutcome) -> None:
    refusals = out.recovery.refusals
    if out.kind == "stalled_feeder":
        # Not a fault: a quick stop. There is nothing to reset; enabling (transition 16)
        # restarts the setpoint link, and the platform is still homed.
        assert out.homed_after_fault
        assert refusals == [
            "dispatch before recovery: the drive is quick_stop_active but not enabled: enable it",
            "fault_reset: the drive is quick_stop_active, not in fault: there is nothing to reset",
        ]
        assert out.recovery.steps == ["enable", "home"]
        return
    code = CODES[out.kind]
    assert refusals[0].startswith(f"dispatch before recovery: the drive is in fault ({code}: ")
    assert refusals[0].endswith("reset the fault, enable the drive, then home it")
    if out.kind == "power_loss":
        # The encoders lost their count with the power: homing again is required.
        assert not out.homed_after_fault
        assert refusals[1:] == [
            "dispatch before homing: the drive is enabled but not homed: home it first"
        ]
    else:
        assert out.homed_after_fault and len(refusals) == 1
    assert out.recovery.steps == ["fault_reset", "enable", "home"]


def test_the_when_points_are_accelerating_cruising_and_decelerating(setup: Setup) -> None:
    _, plan, _ = setup
    speed = {w: float(np.hypot(*plan.velocity_mm_s[target_sample(plan, w)])) for w in WHEN}
    assert speed["start"] == pytest.approx(60.0, abs=1.0)
    assert speed["middle"] == pytest.approx(200.0, abs=0.1)
    assert speed["end"] == pytest.approx(60.0, abs=1.0)


def test_a_feeder_stalled_before_the_run_is_caught_by_the_dispatcher(setup: Setup) -> None:
    """The drive's stream timeout runs only while a stream is open, so frames lost from the
    first one on never reach it: the dispatcher's watchdog ends the run instead of leaving
    it running forever, and enable + home recover as after any stream loss."""
    robot, plan, _ = setup
    sim = SimulatedDrive(robot)
    sim.enable()
    sim.home()
    dispatcher = Dispatcher(sim, RunStore("sqlite://"), robot, clock="simulated")
    try:
        sim.inject_fault("stalled_feeder")
        sim.sync(1)  # the cause strikes while the drive holds at rest, before any stream
        run = dispatcher.dispatch(plan)
        for _ in range(50):  # 10 s of drive time, ten times the watchdog's second
            if dispatcher.current_run() is None:
                break
            dispatcher.tick()
        info = dispatcher.get_run(run.run_id)
        assert info.state is RunState.FAULTED
        assert info.reason == (
            "the drive ran none of the setpoints sent to it for 1 s (its reference: hold): "
            "the setpoint stream is not reaching it"
        )
        assert sim.state is S.QUICK_STOP_ACTIVE and sim.telemetry().at_rest
        sim.enable()
        sim.home()
        again = dispatcher.dispatch(plan)
        for _ in range(MAX_TICKS):
            if dispatcher.current_run() is None:
                break
            dispatcher.tick()
        assert dispatcher.get_run(again.run_id).state is RunState.COMPLETED
    finally:
        dispatcher.stop()
        dispatcher.store.close()
