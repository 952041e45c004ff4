"""One fault, injected into a run at a chosen point of a long straight segment, measured.

Shared by ``test_fault_matrix.py`` (which asserts) and ``bench/fault_matrix.py`` (which
prints docs/fault_matrix.md's table). Everything runs on the simulated clock: the test
thread ticks the dispatcher itself, so every case is deterministic. The drive's cycle runs
in the test's thread (``link="thread"``) or in the drive link process, as in the console
(``link="process"``, lockstep): the same figures either way.

The run is the paper's mission (missions/paper_example.json) from the home pose: an approach
leg to (200, 1300) mm, then segment 1, 1600.8 mm to (1800, 1250) mm in 12.006 s (equal
thirds: accelerating at 50 mm/s^2 for 4 s, cruising at 200 mm/s, decelerating). A cause
strikes at 10 %, 50 % or 90 % of that segment's duration ("start": accelerating through
60 mm/s, "middle": cruising at 200 mm/s, "end": decelerating through 60 mm/s).

What is measured, from the drive's own per-cycle trace (``TracingDrive`` or
``TracingLink`` keeps every ``DriveTrace`` the dispatcher receives). Positions are the
platform's, from the winch encoders (``drive_position_mm``): the string pots are what some
faults corrupt.

- ``speed_at_fault``: the platform's speed in the last cycle before the cause struck.
- ``detection``: from the first cycle the cause acted in to the first cycle of the
  reaction (motion ``ramp`` or ``brake``), and the distance covered meanwhile.
- ``stopping distance``: the path length the platform covers from the last cycle before the
  cause to rest.
- ``allowed``: the peak speed seen during detection times the detection time, plus
  v_r^2 / (2 a) from the speed v_r at the start of the reaction with the run's quick-stop
  deceleration a, plus the servo lag (1 - k_ff) v_r / k_p that the cable closes once its
  reference stops (0.5 mm at 200 mm/s), plus ``TOLERANCE_MM`` for the ramp starting from
  the reference's speed (a few thousandths of a mm/s from the platform's).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from app.drive import Drive, DriveState, DriveTrace, SimulatedDrive, SimulatorConfig
from app.drive.errors import DriveError
from app.errors import ConflictError
from app.link.messages import Chunk
from app.link.process_link import ProcessLink
from app.runs import Dispatcher, RunState, RunStore
from app.runs.program import plan_leg
from cdpr_core import Mission, Plan, RobotConfig, plan_mission

ROOT = Path(__file__).resolve().parents[2]
KINDS = (
    "following_error",
    "slack_cable",
    "overload",
    "sensor_dropout",
    "sensor_jump",
    "stalled_feeder",
    "power_loss",
)
WHEN = {"start": 0.1, "middle": 0.5, "end": 0.9}  # fraction of the segment's duration
SEGMENT = 0  # the paper mission's first segment, its longest straight line
TOLERANCE_MM = 0.05
MAX_TICKS = 2000  # 400 s of drive time at 0.2 s per tick: far beyond any run here


LinkKind = Literal["thread", "process"]


class Traces:
    """Every trace the dispatcher received, and one field of them all, end to end."""

    traces: list[DriveTrace]

    def column(self, name: str) -> NDArray[Any]:
        return np.concatenate([getattr(t, name) for t in self.traces])


class TracingDrive(SimulatedDrive, Traces):
    """A SimulatedDrive that keeps every trace ``sync`` returns (the thread link)."""

    def __init__(self, robot: RobotConfig) -> None:
        super().__init__(robot)
        self.traces = []

    def sync(self, cycles: int) -> DriveTrace:
        trace = super().sync(cycles)
        self.traces.append(trace)
        return trace


class TracingLink(ProcessLink, Traces):
    """The drive link process, lockstep, keeping the trace of every chunk it hands back."""

    def __init__(self, robot: RobotConfig) -> None:
        super().__init__(partial(SimulatedDrive, robot), 0.2, 0.1, paced=False)
        self.traces = []

    def next_chunk(self, lag_s: float = 0.0) -> Chunk | None:
        chunk = super().next_chunk(lag_s)
        if chunk is not None:
            self.traces.append(chunk.trace)
        return chunk


@dataclass
class Recovery:
    """What it took to run again, and whether the next run completed."""

    steps: list[str] = field(default_factory=list)
    refusals: list[str] = field(default_factory=list)  # what the drive or dispatcher refused
    run_state: RunState | None = None
    run_reason: str | None = None

    @property
    def ok(self) -> bool:
        return self.run_state is RunState.COMPLETED


@dataclass
class FaultOutcome:
    """One case of the matrix, measured (see the module docstring)."""

    kind: str
    when: str
    target_sample: int  # the mission sample the cause was aimed at
    strike_offset_mm: float  # platform at the strike vs the plan at target_sample
    rate_hz: float
    decel_mm_s2: float
    speed_at_fault_mm_s: float
    speed_at_reaction_mm_s: float
    peak_detection_speed_mm_s: float
    detection_s: float
    detection_mm: float
    detection_bound_s: float  # what the drive's windows allow, from the trace
    braking_mm: float
    braking_allowed_mm: float
    stopping_mm: float
    allowed_mm: float
    drive_state: DriveState
    drive_at_rest: bool
    homed_after_fault: bool
    fault_code: str | None  # what the drive reports (telemetry, or the stop's EMCY data)
    emcy_code: str | None
    fault_message: str | None
    run_state: RunState
    run_reason: str
    events: list[dict[str, Any]]
    recovery: Recovery
    wall_s: float = 0.0

    @property
    def within_bound(self) -> bool:
        return self.stopping_mm <= self.allowed_mm


def paper_setup() -> tuple[RobotConfig, Plan, Plan]:
    """The default robot, the paper's plan, and the approach leg the dispatcher will plan."""
    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    mission = Mission.load(ROOT / "missions" / "paper_example.json")
    plan = plan_mission(mission, robot)
    approach = plan_leg(robot, mission, robot.home_mm, plan.position_mm[0], "approach")
    return robot, plan, approach


def target_sample(plan: Plan, when: str) -> int:
    segment = plan.segments[SEGMENT]
    span = segment.last_sample - segment.first_sample
    return segment.first_sample + round(WHEN[when] * span)


def _tick_until_idle(dispatcher: Dispatcher) -> None:
    for _ in range(MAX_TICKS):
        if dispatcher.current_run() is None:
            return
        dispatcher.tick()
    raise AssertionError(f"the run is still active after {MAX_TICKS} ticks")


def _speeds(position_mm: NDArray[np.float64], rate_hz: float) -> NDArray[np.float64]:
    """Speed in each cycle (backward difference; 0 in the first)."""
    step = np.hypot(*np.diff(position_mm, axis=0).T)
    return np.concatenate([[0.0], step]) * rate_hz


def _path_mm(position_mm: NDArray[np.float64]) -> float:
    return float(np.hypot(*np.diff(position_mm, axis=0).T).sum())


def run_case(
    kind: str,
    when: str,
    setup: tuple[RobotConfig, Plan, Plan] | None = None,
    link: LinkKind = "thread",
) -> FaultOutcome:
    """Dispatch the paper's plan, strike ``kind`` at ``when`` of segment 1, measure the stop,
    then recover (reset, enable, home as each fault needs) and run the plan again."""
    wall = time.perf_counter()
    robot, plan, approach = setup or paper_setup()
    store = RunStore("sqlite://")
    tracer: Traces
    if link == "process":
        tracer = linked = TracingLink(robot)
        sim: Drive = linked.drive
        dispatcher = Dispatcher(sim, store, robot, clock="simulated", link=linked)
    else:
        tracer = sim = TracingDrive(robot)
        dispatcher = Dispatcher(sim, store, robot, clock="simulated")
    sim.enable()
    sim.home()
    injector = sim.fault_injector
    assert injector is not None
    try:
        sample = target_sample(plan, when)
        rate = plan.control_rate_hz
        # The first tick streams the approach (its sample 0 is where the platform already
        # is), then the mission; the drive runs one setpoint per cycle from the next cycle.
        after_s = (approach.t_s.size - 1 + sample) / rate
        t_inject = sim.telemetry().t_s
        injector.inject_fault(kind, after_s=after_s)
        run = dispatcher.dispatch(plan)
        _tick_until_idle(dispatcher)
        outcome = _measure(
            kind, when, sample, t_inject + after_s, tracer, sim, dispatcher, plan, run
        )
        outcome.recovery = _recover(kind, sim, dispatcher, plan)
    finally:
        dispatcher.stop()
        dispatcher.link.close()
        store.close()
    outcome.wall_s = time.perf_counter() - wall
    return outcome


def _measure(
    kind: str,
    when: str,
    sample: int,
    t_strike_s: float,
    drive: Traces,
    sim: Drive,
    dispatcher: Dispatcher,
    plan: Plan,
    run: Any,
) -> FaultOutcome:
    cfg = SimulatorConfig()  # the simulator's, on either link: SimulatedDrive(robot)'s own
    telemetry = sim.telemetry()
    rate = telemetry.control_rate_hz
    a = telemetry.quick_stop_decel_mm_s2
    t = drive.column("t_s")
    position = drive.column("drive_position_mm")
    motion = drive.column("motion")
    fe = drive.column("following_error_mm")
    speed = _speeds(position, rate)
    # First cycle the cause acts in: the one after the scheduled cycle.
    first = int(np.searchsorted(t, t_strike_s + 0.5 / rate))
    reacting = np.flatnonzero(np.isin(motion[first:], ("ramp", "brake")))
    if reacting.size == 0:
        raise AssertionError(f"{kind} at {when}: the drive never reacted")
    react = first + int(reacting[0])
    before = first - 1  # the last cycle before the cause struck
    v_fault = float(speed[before])
    v_react = float(speed[react - 1])
    v_peak = float(speed[before:react].max()) if react > before else v_fault
    detection_s = float(t[react - 1] - t[before])
    detection_mm = _path_mm(position[before:react])
    tuning = cfg.tuning
    lag = (1 - tuning.feed_forward) * v_react / tuning.position_gain_1_s
    braking_allowed = v_react**2 / (2 * a) + lag + TOLERANCE_MM
    allowed = v_peak * detection_s + braking_allowed
    ms = 1.0 / rate
    if kind == "power_loss":
        bound = ms
    elif kind in ("slack_cable", "overload"):
        bound = cfg.tension_timeout_s + ms
    elif kind in ("sensor_dropout", "sensor_jump"):
        bound = cfg.sensor_timeout_s + ms
    elif kind == "following_error":
        beyond = np.flatnonzero(np.abs(fe[first:]).max(axis=1) > cfg.following_error_window_mm)
        t_beyond = float(t[first + int(beyond[0])]) if beyond.size else math.inf
        bound = t_beyond - float(t[before]) + cfg.following_error_timeout_s + ms
    else:  # stalled_feeder: the buffer already sent runs out, then the stream timeout
        streamed = np.flatnonzero(motion[first:react] == "stream")
        t_dry = float(t[first + int(streamed[-1])]) if streamed.size else float(t[before])
        bound = t_dry - float(t[before]) + cfg.stream_timeout_s + ms
    info = dispatcher.get_run(run.run_id)
    events = dispatcher.events(run.run_id)
    fault = telemetry.fault
    if fault is not None:
        code, emcy, message = str(fault.code), fault.to_dict()["emcy_code"], fault.message
    else:  # a stop reported like a fault (stalled_feeder): its EMCY data is in the event
        faults = [e["data"]["fault"] for e in events if e["kind"] == "fault"]
        code = faults[0]["code"] if faults else None
        emcy = faults[0]["emcy_code"] if faults else None
        message = telemetry.stop_reason
    return FaultOutcome(
        kind=kind,
        when=when,
        target_sample=sample,
        strike_offset_mm=float(np.hypot(*(position[before] - plan.position_mm[sample]))),
        rate_hz=rate,
        decel_mm_s2=a,
        speed_at_fault_mm_s=v_fault,
        speed_at_reaction_mm_s=v_react,
        peak_detection_speed_mm_s=v_peak,
        detection_s=detection_s,
        detection_mm=detection_mm,
        detection_bound_s=bound,
        braking_mm=_path_mm(position[react - 1 :]),
        braking_allowed_mm=braking_allowed,
        stopping_mm=_path_mm(position[before:]),
        allowed_mm=allowed,
        drive_state=telemetry.state,
        drive_at_rest=telemetry.at_rest and max(map(abs, telemetry.cable_speed_mm_s)) < 0.5,
        homed_after_fault=telemetry.homed,
        fault_code=code,
        emcy_code=emcy,
        fault_message=message,
        run_state=info.state,
        run_reason=info.reason or "",
        events=events,
        recovery=Recovery(),
    )


def _recover(kind: str, sim: Drive, dispatcher: Dispatcher, plan: Plan) -> Recovery:
    """Reset, enable, home as the drive asks, then run the plan again to its end."""
    out = Recovery()

    def refused(step: str, action: Any) -> None:
        try:
            action()
        except (ConflictError, DriveError) as exc:
            out.refusals.append(f"{step}: {exc.detail}")
        else:
            out.refusals.append(f"{step}: accepted (expected a refusal)")

    refused("dispatch before recovery", lambda: dispatcher.dispatch(plan))
    if sim.state is DriveState.FAULT:
        sim.fault_reset()
        out.steps.append("fault_reset")
    else:
        refused("fault_reset", sim.fault_reset)
    sim.enable()
    out.steps.append("enable")
    if not sim.telemetry().homed:
        refused("dispatch before homing", lambda: dispatcher.dispatch(plan))
    sim.home()
    out.steps.append("home")
    run = dispatcher.dispatch(plan)
    _tick_until_idle(dispatcher)
    info = dispatcher.get_run(run.run_id)
    out.run_state, out.run_reason = info.state, info.reason
    return out


def all_cases() -> list[tuple[str, str]]:
    return [(kind, when) for kind in KINDS for when in WHEN]
