"""Run a plan on the drive, one run at a time, and record everything that happens.

The drive's cycle is the link's (app/link/): every tick it streams the next setpoints of
the run's program (a little ahead, as a fieldbus master would), lets the drive run
``tick_s`` of control cycles (``drive.sync``) and hands back what came of it, a ``Chunk``.
The console's link runs in a process of its own (``ProcessLink``); ``LocalLink`` runs it
in this thread. The dispatcher decides: it starts, pauses, resumes and ends runs, and
records what each chunk says: state changes, faults, a capture at each dwell, telemetry
decimated to about 50 Hz. With ``clock="realtime"`` the ticks keep to the wall clock (the
link process paces itself; a local link is paced by this loop's thread); with
``clock="simulated"`` they run as fast as the CPU allows (or a test calls ``tick`` itself
without starting the thread).

Commands (pause, resume, abort, emergency stop) take effect at once on the drive; the loop
notices their consequences. Every public method is safe to call from any thread.

The drive's own commands go through the dispatcher too, under its lock, so none can slip in
between a dispatch and the run's start. While it holds a run (queued, running, paused, or
ended and still coming to rest) ``enable`` and ``home`` are refused in words: homing
redefines the position the run follows, and the run owns the drive's state (an enable
during an abort's quick stop would cut the stop short).
``disable`` is accepted at any moment, since it is a way to stop: during a run it ends the
run as an abort does (along the path at the maximum deceleration, then disabled at rest).
``fault_reset`` is accepted at any moment: it only leaves fault, which moves nothing.

Drive events belong to the run during which they happened: those the drive reported before
the run was queued (an enable, a home) are logged, not recorded in the run.

Cadence (``cadence()``, in the snapshot), counted while a run is active: ``run_ticks``;
``buffer_underrun_cycles``, the cycles the drive ran with its setpoint buffer dry;
``max_tick_lag_s``, the worst lateness of a realtime tick behind its wall-clock slot; and,
realtime only, ``wall_clock_underrun_ticks`` and ``wall_clock_starved_s``: the feeds that
came later than the setpoints the previous feed had buffered, and the time by which, summed.
The simulator waits for the loop, so its buffer never runs dry; a drive running on wall
time would have run dry for ``wall_clock_starved_s`` (see ``app/link/wall_clock.py``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Literal, TypeVar

import numpy as np

from app.drive.errors import DriveError, DriveLinkLostError
from app.drive.motion import Motion
from app.drive.protocol import Drive, DriveEvent, DriveTelemetry, DriveTrace
from app.drive.state_machine import POWERED, DriveState
from app.drive.status_words import drive_status
from app.errors import ConflictError
from app.link.cycle import Cycle
from app.link.local import LocalLink
from app.link.messages import Chunk, StreamOpened
from app.link.protocol import Link
from app.plant.plan_checks import defect_address, station_moved_words
from app.runs.captures import CaptureJobs
from app.runs.continuation import annotate_report
from app.runs.models import ACTIVE_STATES, RunInfo, RunState, utc_now
from app.runs.program import Piece, Program, plan_leg
from app.runs.recording import Recording
from app.runs.report import build_report
from app.runs.settle_watch import predicted_settle
from app.runs.snapshot import Cadence, Snapshot
from app.runs.store import RunStore
from app.runs.stream_position import StreamPosition
from cdpr_core import Plan, RobotConfig, Station

log = logging.getLogger("cdpr.dispatcher")
Clock = Literal["realtime", "simulated"]
T = TypeVar("T")
R = RunState
DISABLED_DURING_RUN = "drive disabled by the operator during the run"
LOOKAHEAD_S = 0.1  # setpoints the drive holds beyond the next tick


def default_tick_s(clock: Clock) -> float:
    """Real time: 50 ticks per second (telemetry and commands every 20 ms); simulated:
    longer ticks, because the per-tick overhead is what costs there."""
    return 0.02 if clock == "realtime" else 0.2


class Closing(StrEnum):
    """What an ended run does with the drive once it is at rest, then it lets go of it."""

    DISABLE = "disable"  # remove power (an abort, an emergency stop, a disable)
    RELEASE = "release"  # leave it as it is, free for the next run


@dataclass
class _Run:
    """The active run, as the loop sees it (guarded by the dispatcher's lock).

    Its own state machine is ``state`` (RunState) with ``resume_pending`` (resumed, waiting
    for the drive to be at rest before streaming the rest) and ``closing`` (ended: what
    happens at rest). The stream's position and the record's figures are typed parts of
    their own, ``stream`` and ``recording``, kept apart so the drive link process can own
    the first and the web process the second.
    """

    run_id: str
    plan: Plan
    created_at: str
    decel_mm_s2: float
    stream: StreamPosition
    recording: Recording
    state: RunState = R.QUEUED
    started_at: str | None = None
    ended_at: str | None = None
    reason: str | None = None
    resume_pending: bool = False
    closing: Closing | None = None  # set when the run ends, while the drive comes to rest
    # The link's chunks before this one hold what came before the run: before its dispatch,
    # then (from its start) before its stream opened.
    first_chunk: int = 0

    def info(self) -> RunInfo:
        return RunInfo(
            run_id=self.run_id,
            plan_id=self.plan.plan_id,
            mission_name=self.plan.mission.name,
            state=self.state,
            progress=self.recording.progress,
            created_at=self.created_at,
            started_at=self.started_at,
            ended_at=self.ended_at,
            reason=self.reason,
            stopping=self.state not in ACTIVE_STATES,  # held after its end: coming to rest
        )


def _xy(point: Any) -> list[float] | None:
    if point is None or not np.isfinite(point).all():
        return None
    return [float(point[0]), float(point[1])]


class Dispatcher:
    """Dispatches plans to a drive and keeps the run record (see the module docstring)."""

    def __init__(
        self,
        drive: Drive,
        store: RunStore,
        robot: RobotConfig,
        clock: Clock = "realtime",
        *,
        tick_s: float | None = None,
        start_tolerance_mm: float = 0.5,
        lookahead_s: float = LOOKAHEAD_S,
        telemetry_rate_hz: float = 50.0,
        settle_mm: float = 0.05,
        settle_timeout_s: float = 1.0,
        stall_timeout_s: float = 1.0,
        release_wait_s: float = 1.0,
        wall_clock: Callable[[], float] = time.monotonic,
        cameras: CaptureJobs | None = None,
        station: Callable[[], Station | None] = lambda: None,
        link: Link | None = None,
    ) -> None:
        if clock not in ("realtime", "simulated"):
            raise ValueError(f"clock must be 'realtime' or 'simulated', got {clock!r}")
        self.store = store
        self.robot = robot
        self.clock: Clock = clock
        self.tick_s = tick_s if tick_s is not None else default_tick_s(clock)
        self.start_tolerance_mm = start_tolerance_mm
        self.lookahead_s = lookahead_s
        self.telemetry_rate_hz = telemetry_rate_hz
        self.settle_mm = settle_mm
        self.settle_timeout_s = settle_timeout_s
        # A backstop for setpoints the drive never runs (its own stream timeout only runs
        # while a stream is open): a running run with setpoints left ends faulted.
        self.stall_timeout_s = stall_timeout_s
        # How long enable and home wait for a run that has ended to release the drive
        # (it is coming to rest) before they are refused; only while the loop runs.
        self.release_wait_s = release_wait_s
        # ``link``: the console's (its drive is ``drive``); else the drive's cycle runs here.
        self.link: Link = link or LocalLink(
            Cycle(
                drive,
                self.tick_s,
                lookahead_s,
                wall_clock=wall_clock,  # for the wall-clock starvation count (realtime)
                count_starvation=clock == "realtime",
            )
        )
        self.drive = self.link.drive
        self.cameras = cameras  # the camera's pictures at each dwell (app/runs/captures.py)
        self._station = station  # where the frame stands now (app.plant), None: unknown
        self._starved = (0, 0.0)  # the link's wall-clock starvation: feeds, seconds
        self.recovered: list[RunInfo] = []
        self._lock = threading.RLock()
        self._changed = threading.Condition(self._lock)
        self._active: _Run | None = None
        self._disable_at_rest = False
        # An emergency stop stays latched until acknowledged (fault_reset): one enable must
        # not re-arm the drive after it. The time it was pressed, or None.
        self._estop_latched_at: str | None = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._last_error = ""
        # Cadence while a run is active, since start (read-only, in the snapshot): ticks run,
        # cycles the drive ran with its setpoint buffer dry (the stream open but empty), and
        # the worst lateness of a tick behind its wall-clock slot (realtime only).
        self._run_ticks = 0
        self._underrun_cycles = 0
        self._max_tick_lag_s = 0.0

    # --- lifecycle -------------------------------------------------------------------

    def start(self) -> None:
        """Mark runs a dead process left active as interrupted, then start the loop thread."""
        with self._lock:
            if self._thread is not None:
                return
            self.recovered = self.store.mark_interrupted()
            for info in self.recovered:
                log.warning("run %s was interrupted: %s", info.run_id, info.reason)
            self._stopping.clear()
            self._thread = threading.Thread(target=self._loop, name="cdpr-dispatcher", daemon=True)
            self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the loop; a run still active decelerates along the path and is interrupted."""
        thread = self._thread
        if thread is None:
            self._shutdown()
            return
        self._stopping.set()
        with self._changed:
            self._changed.notify_all()
        thread.join(timeout_s)
        self._thread = None

    def tick(self) -> None:
        """One loop step in the caller's thread (for tests and tools, with the loop stopped)."""
        if self._thread is not None:
            raise ConflictError("the dispatcher's loop is running: it ticks by itself")
        self._tick(idle_sync=True)

    # --- dispatching and commands ----------------------------------------------------

    def dispatch(
        self,
        plan: Plan,
        move_to_start: bool = True,
        continues: tuple[str, list[int]] | None = None,
    ) -> RunInfo:
        """Queue ``plan`` (the arrays the operator previewed) to run next; ConflictError in
        words when a run is active, the drive is not ready, or the platform is elsewhere and
        ``move_to_start`` is False. ``continues``: the run this one continues and the source
        waypoint of each defect (app/runs/continuation.py), stored with the run."""
        with self._lock:
            if self._active is not None:
                run = self._active
                if run.state not in ACTIVE_STATES:
                    words = (
                        f"run {run.run_id} has ended ({run.state}) but the platform is still "
                        f"coming to rest (GET /api/v1/runs/{run.run_id} says stopping: true "
                        "until it is): dispatch again once it is at rest"
                    )
                else:
                    words = (
                        f"run {run.run_id} is {run.state}: one run at a time; wait for it to "
                        "end or abort it"
                    )
                raise ConflictError(
                    words,
                    run_id=run.run_id,
                )
            self._check_plan(plan)
            self._refuse_while_latched("dispatch a run")
            telemetry = self.drive.telemetry()
            self._check_drive(telemetry)
            here = telemetry.reference_position_mm
            if here is None:
                raise ConflictError("the drive cannot tell where the platform is: home it")
            start = plan.position_mm[0]
            distance = float(np.hypot(*(start - np.asarray(here))))
            pieces = []
            if distance > self.start_tolerance_mm:
                if not move_to_start:
                    raise ConflictError(
                        f"the platform is at ({here[0]:.1f}, {here[1]:.1f}) mm, {distance:.1f} mm "
                        f"from the mission start ({start[0]:.1f}, {start[1]:.1f}) mm: move it "
                        "there first, or dispatch with move_to_start",
                        distance_mm=distance,
                    )
                approach = plan_leg(self.robot, plan.mission, np.asarray(here), start, "approach")
                pieces.append(Piece(approach, "approach", 1, approach.t_s.size))
            pieces.append(Piece(plan, "mission", 0, plan.t_s.size))
            # What the drive did before now (an enable, a home) is not part of this run;
            # asked of the link before anything is stored (a lost link stores nothing).
            events, first_chunk = self.link.take_events()
            run = _Run(
                run_id=uuid.uuid4().hex,
                plan=plan,
                created_at=utc_now(),
                decel_mm_s2=self._stop_decel(pieces),
                stream=StreamPosition(Program(pieces)),
                recording=Recording({d["sample"]: d for d in _defects(plan)}, plan.t_s.size),
                first_chunk=first_chunk,
            )
            self.store.create_run(
                run.info(), plan.summary(), plan.mission.to_json(), _defects(plan), continues
            )
            approach_words = (
                f"; approach of {distance:.1f} mm from ({here[0]:.1f}, {here[1]:.1f}) mm first"
                if len(pieces) > 1
                else ""
            )
            self._record(
                run,
                "state",
                f"queued plan {plan.plan_id} ({plan.mission.name}){approach_words}",
                {"state": str(R.QUEUED), "approach_mm": distance if len(pieces) > 1 else 0.0},
            )
            self._log_unowned(events)
            self._active = run
            self._changed.notify_all()
            return run.info()

    def pause(self, run_id: str) -> RunInfo:
        """Decelerate along the path and hold; the run is paused."""
        with self._lock:
            run = self._require_active(run_id, "pause")
            if run.state is not R.RUNNING:
                raise ConflictError(f"run {run_id} is {run.state}: only a running run can pause")
            if not run.resume_pending:
                self.link.close_stream()  # first: nothing more of it reaches the drive
                self.drive.halt()
            run.resume_pending = False
            self._set_state(run, R.PAUSED, "paused by the operator")
            return run.info()

    def resume(self, run_id: str) -> RunInfo:
        """Continue a paused run from where it stopped (rejoining the path if it stopped
        between waypoints)."""
        with self._lock:
            run = self._require_active(run_id, "resume")
            if run.state is not R.PAUSED:
                raise ConflictError(f"run {run_id} is {run.state}: only a paused run can resume")
            run.resume_pending = True
            self._set_state(run, R.RUNNING, "resumed by the operator")
            self._changed.notify_all()
            return run.info()

    def abort(self, run_id: str) -> RunInfo:
        """Decelerate to rest along the path at the maximum deceleration, then disable."""
        with self._lock:
            run = self._require_active(run_id, "abort")
            self._stop_run(run, R.ABORTED, "aborted by the operator")
            return run.info()

    def emergency_stop(self) -> None:
        """Accepted in every state, from every client, with or without a run. It latches:
        enable and dispatch are refused until ``fault_reset`` acknowledges it."""
        with self._lock:
            run = self._active
            # Latched first: a stop that cannot reach the drive (its link is restarting,
            # DriveLinkLostError) still keeps the next drive from being enabled.
            if self._estop_latched_at is None:
                self._estop_latched_at = utc_now()
                log.warning("emergency stop latched")
            self.link.close_stream()
            self.drive.quick_stop("emergency stop")
            if run is not None and run.state in ACTIVE_STATES:
                self._stop_run(run, R.ABORTED, "emergency stop")
            elif run is not None:
                run.closing = Closing.DISABLE
                self._record(run, "command", "emergency stop (the run had already ended)", {})
            if self._active is None:  # no run owns the drive: disable it once at rest
                if self.drive.telemetry().at_rest:
                    self.drive.disable()
                else:
                    self._disable_at_rest = True
            self._changed.notify_all()

    # --- the drive's own commands (see the module docstring) -------------------------

    def enable(self) -> None:
        """Power the winches; ConflictError in words while a run holds the drive or an
        emergency stop is latched."""
        with self._lock:
            self._refuse_during_run("enabled", "the run owns the drive's state")
            self._refuse_while_latched("enable the drive")
            self.drive.enable()

    def home(self) -> None:
        """Set the measured lengths to the home pose's; ConflictError in words while a run
        holds the drive."""
        with self._lock:
            self._refuse_during_run("homed", "homing redefines the position the run follows")
            self.drive.home()

    def fault_reset(self) -> None:
        """Acknowledge a latched emergency stop, and leave fault for switch_on_disabled
        (moves nothing, so accepted during a run)."""
        with self._lock:
            latched = self._estop_latched_at is not None
            if latched:
                self._estop_latched_at = None
                log.warning("emergency stop acknowledged")
            state = self.drive.telemetry().state
            if state is DriveState.FAULT_REACTION_ACTIVE and not latched:
                raise ConflictError(
                    "the drive is still braking in its fault reaction: reset the fault once "
                    "it is at rest (GET /api/v1/drive says state 'fault' then, in about a "
                    "second)",
                    drive_state=str(state),
                )
            if not latched or state is DriveState.FAULT:
                self.drive.fault_reset()

    @property
    def estop_latched_at(self) -> str | None:
        """When the emergency stop that is still latched was pressed; None when there is none."""
        with self._lock:
            return self._estop_latched_at

    def _refuse_while_latched(self, action: str) -> None:
        if self._estop_latched_at is not None:
            raise ConflictError(
                f"the emergency stop pressed at {self._estop_latched_at} is still latched: "
                "acknowledge it (POST /api/v1/drive/reset, the page's Acknowledge button, or "
                f"Fault reset in the scene) before you {action}",
                estop_latched_at=self._estop_latched_at,
            )

    def disable(self) -> None:
        """Remove power, at any moment: during a run it ends the run as an abort does, and the
        drive is disabled once at rest."""
        with self._lock:
            run = self._active
            if run is not None and run.state in ACTIVE_STATES:
                self._stop_run(run, R.ABORTED, DISABLED_DURING_RUN)
            elif run is not None:  # ended, still coming to rest: disable, not just release
                run.closing = Closing.DISABLE
                self._record(
                    run, "command", "drive disable (the run had already ended): at rest", {}
                )
            if self._active is None:  # a queued run ended at once, or there was none
                self.drive.disable()
            self._changed.notify_all()

    def _refuse_during_run(self, done: str, why: str) -> None:
        """ConflictError while a run holds the drive; a run that has ended and is coming to
        rest is waited for (``release_wait_s``) when the loop runs."""
        run = self._active
        if run is not None and run.state not in ACTIVE_STATES and self._thread is not None:
            deadline = time.monotonic() + self.release_wait_s
            while self._active is run and (left := deadline - time.monotonic()) > 0:
                self._changed.wait(left)
            run = self._active
        if run is None:
            return
        if run.state in ACTIVE_STATES:
            raise ConflictError(
                f"run {run.run_id} is {run.state}: the drive cannot be {done} during a run "
                f"({why}); wait for the run to end, or abort it",
                run_id=run.run_id,
            )
        raise ConflictError(
            f"run {run.run_id} has ended ({run.state}) but is still bringing the drive to rest: "
            f"the drive can be {done} once it is at rest",
            run_id=run.run_id,
        )

    def while_no_run(self, change: Callable[[], T], what: str = "the frame moved") -> T:
        """``change()`` under the dispatch lock, refused (409) while a run holds the drive:
        no plan is dispatched while it runs, none is running when it is done."""
        with self._lock:
            run = self._active
            if run is not None:
                raise ConflictError(
                    f"run {run.run_id} is {run.state}: {what} cannot be recorded during a run; "
                    "wait for it to end, or abort it",
                    run_id=run.run_id,
                )
            return change()

    # --- reading ---------------------------------------------------------------------

    def current_run(self) -> RunInfo | None:
        with self._lock:
            return None if self._active is None else self._active.info()

    def get_run(self, run_id: str) -> RunInfo:
        with self._lock:
            if self._active is not None and self._active.run_id == run_id:
                return self._active.info()
        return self.store.get_run(run_id)

    def list_runs(self, limit: int = 50, offset: int = 0) -> list[RunInfo]:
        """Newest first."""
        runs = self.store.list_runs(limit, offset)
        active = self.current_run()
        if active is None:
            return runs
        return [active if r.run_id == active.run_id else r for r in runs]

    def events(self, run_id: str) -> list[dict[str, Any]]:
        return self.store.events(run_id)

    def telemetry(self, run_id: str) -> list[dict[str, Any]]:
        return self.store.telemetry(run_id)

    def report(self, run_id: str) -> dict[str, Any]:
        """The run's report, with which run captured each defect (app/runs/continuation.py)."""
        return annotate_report(self._own_report(run_id), run_id, self.store, self._own_report)

    def _own_report(self, run_id: str) -> dict[str, Any]:
        info = self.get_run(run_id)
        return build_report(
            info,
            self.store.run_record(run_id),
            self.store.events(run_id),
            self.store.telemetry(run_id),
            None if self.cameras is None else self.cameras.by_waypoint(run_id),
        )

    def snapshot(self) -> Snapshot:
        """The live state for the telemetry socket and the scene (app/runs/snapshot.py)."""
        telemetry = self.drive.telemetry()
        with self._lock:  # one wait for the realtime loop's tick, not one per figure
            run = self.current_run()
            cadence = self.cadence()
            latched = self._estop_latched_at
        return Snapshot(
            at=utc_now(),
            drive=telemetry,
            run=run,
            cadence=cadence,
            estop_latched_at=latched,
            status=drive_status(telemetry, latched),
        )

    def cadence(self) -> Cadence:
        """How the loop kept pace during runs (see ``__init__``), with its tick and lookahead:
        a tick later than ``lookahead_s`` would starve a drive that runs on wall time."""
        with self._lock:
            return Cadence(
                run_ticks=self._run_ticks,
                buffer_underrun_cycles=self._underrun_cycles,
                max_tick_lag_s=self._max_tick_lag_s,
                wall_clock_underrun_ticks=self._starved[0],
                wall_clock_starved_s=self._starved[1],
                tick_s=self.tick_s,
                lookahead_s=self.lookahead_s,
            )

    def wait(self, run_id: str, timeout_s: float = 30.0) -> RunInfo:
        """Block until ``run_id`` has ended and released the drive (for tests and tools)."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while self._active is not None and self._active.run_id == run_id:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"run {run_id} is still {self._active.state}")
                self._changed.wait(min(left, 0.1))
        return self.get_run(run_id)

    # --- checks ----------------------------------------------------------------------

    def _check_plan(self, plan: Plan) -> None:
        if plan.robot != self.robot:
            raise ConflictError(
                f"plan {plan.plan_id} was made for a different robot than the one connected: "
                "plan the mission again"
            )
        station = self._station()
        if plan.station is not None and station is not None and plan.station != station:
            raise ConflictError(
                station_moved_words(plan, station), plan_station=plan.station.model_dump()
            )
        if plan.violations:
            raise ConflictError(
                f"plan {plan.plan_id} is infeasible ({len(plan.violations)} violation(s), "
                f"first: {plan.violations[0].message}): it cannot be dispatched"
            )

    @staticmethod
    def _check_drive(telemetry: DriveTelemetry) -> None:
        state = telemetry.state
        if state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
            what = (
                f" ({telemetry.fault.code}: {telemetry.fault.message})" if telemetry.fault else ""
            )
            raise ConflictError(
                f"the drive is in {state}{what}: reset the fault, enable the drive, then home it",
                drive_state=str(state),
            )
        if state is not DriveState.OPERATION_ENABLED:
            then = "" if telemetry.homed else ", then home it"
            raise ConflictError(
                f"the drive is {state} but not enabled: enable it{then}",
                drive_state=str(state),
            )
        if not telemetry.homed:
            raise ConflictError(
                "the drive is enabled but not homed: home it first", drive_state=str(state)
            )
        if not telemetry.at_rest:
            raise ConflictError("the platform is still moving: dispatch when it is at rest")

    def _stop_decel(self, pieces: list[Piece]) -> float:
        """The quick-stop deceleration: the mission's a_max (the robot's cable acceleration
        limit when the profile has none), and never below any segment's own deceleration,
        so a stop along a segment ends before its end."""
        a_max = pieces[-1].plan.mission.profile.a_max_mm_s2
        decel = self.robot.cable_accel_max_mm_s2 if a_max is None else a_max
        for piece in pieces:
            for seg in piece.plan.segments:
                decel = max(decel, seg.accel_mm_s2)
        return float(decel)

    def _require_active(self, run_id: str, action: str) -> _Run:
        run = self._active
        if run is not None and run.run_id == run_id and run.state in ACTIVE_STATES:
            return run
        info = self.get_run(run_id)  # NotFoundError when unknown
        raise ConflictError(f"run {run_id} is {info.state}: it cannot {action}", run_id=run_id)

    # --- the loop --------------------------------------------------------------------

    def _loop(self) -> None:
        next_at = time.monotonic()
        while not self._stopping.is_set():
            lag_s = 0.0
            if self.link.paces:
                pass  # the link process keeps the slots: a tick waits for its next chunk
            elif self.clock == "realtime":
                next_at += self.tick_s
                delay = next_at - time.monotonic()
                if delay > 0:
                    self._stopping.wait(delay)
                elif delay < -1.0:  # fell far behind (a suspended process): do not burst
                    next_at = time.monotonic()
                lag_s = max(-delay, time.monotonic() - next_at)  # how late this tick starts
            else:
                with self._changed:
                    while not self._needs_ticks() and not self._stopping.is_set():
                        self._changed.wait(0.1)
            if self._stopping.is_set():
                break
            self._tick(idle_sync=self.clock == "realtime", lag_s=lag_s)
        self._shutdown()

    def _needs_ticks(self) -> bool:
        return self._active is not None or self._disable_at_rest

    def _tick(self, idle_sync: bool, lag_s: float = 0.0) -> None:
        try:
            with self._lock:
                run = self._active
                if run is not None:
                    if run.state is R.QUEUED:
                        self._begin(run)
                    self._resume_at_rest(run)
                elif not (idle_sync or self._disable_at_rest or self.link.paces):
                    return
            chunk = self.link.next_chunk(lag_s)  # the link feeds and syncs (outside the lock)
            if chunk is None:
                return  # a pacing link sent nothing for a second: look at the run again
            with self._lock:
                run = self._active
                # A run owns the chunks the link made after its start (or after it ended
                # without one): not those of before, which a paced link may still be
                # delivering, nor any while it is queued (dispatched during this wait).
                owned = (
                    run is not None
                    and run.state is not R.QUEUED
                    and chunk.number >= run.first_chunk
                )
                self._absorb(chunk, run if owned else None)
        except DriveLinkLostError as exc:
            self._link_lost(exc)
        except Exception as exc:  # keep the loop alive; the run ends with the reason
            if repr(exc) != self._last_error:  # once per distinct error, not 50 times a second
                log.exception("dispatcher tick failed")
                self._last_error = repr(exc)
            with self._lock:
                run = self._active
                if run is not None:
                    # The loop cannot be trusted to bring the run to rest: stop the drive,
                    # end the run and free the slot at once.
                    try:
                        self.link.close_stream()
                        self.drive.quick_stop(f"internal error: {exc}")
                    finally:
                        if run.state in ACTIVE_STATES:
                            self._end(
                                run, R.FAULTED, f"internal error in the dispatcher: {exc}", None
                            )
                        self._release()

    def _link_lost(self, exc: DriveLinkLostError) -> None:
        """The link process died: the run it carried is interrupted, and a new link starts
        (its drive disabled and not homed, as after any restart)."""
        with self._lock:
            run = self._active
            if run is not None:
                if run.state in ACTIVE_STATES:
                    self._end(run, R.INTERRUPTED, f"the drive link was lost: {exc.detail}", None)
                self._record(run, "drive", "the drive link restarts: enable and home again", {})
                self._release()
        if self._stopping.is_set():
            return  # the console is stopping: no new link
        try:
            self.link.restart()
        except Exception:  # noqa: BLE001  (tried again at the next tick)
            log.exception("the drive link did not restart")
            self._stopping.wait(1.0)

    def _begin(self, run: _Run) -> None:
        telemetry = self.drive.telemetry()
        try:
            self._check_drive(telemetry)
            self.drive.configure(run.plan.control_rate_hz, run.decel_mm_s2)
            opened = self._open(run, run.stream.program)
        except (ConflictError, DriveError, ValueError) as exc:
            self._end(run, R.FAULTED, f"the run could not start: {exc}", Closing.RELEASE)
            return
        # Record times count from the drive's time at the opening, and the run's chunks from
        # the first made after it (a paced link's telemetry here may be a tick behind).
        run.recording.t0_s = opened.t_s
        run.first_chunk = opened.next_chunk
        run.started_at = utc_now()
        self._set_state(run, R.RUNNING, "started")

    def _open(self, run: _Run, program: Program) -> StreamOpened:
        """Hand ``program`` to the link: it streams it from its next tick on."""
        opened = self.link.open_stream(program.setpoints_mm())
        run.stream.restart(program, opened.base, opened.t_s, opened.stream_id)
        return opened

    def _resume_at_rest(self, run: _Run) -> None:
        """A resumed run streams the rest once the drive has come to rest from the pause."""
        if not run.resume_pending or run.state is not R.RUNNING or run.closing is not None:
            return
        stream = run.stream
        telemetry = self.drive.telemetry()
        if telemetry.state is not DriveState.OPERATION_ENABLED:
            return
        if not (telemetry.at_rest and telemetry.motion is Motion.HOLD):
            return  # still decelerating from the pause
        if stream.at_end:
            # Paused while settling after the last setpoint: nothing is left to stream,
            # so settle again (a fresh window) instead of waiting for setpoints.
            run.resume_pending = False
            stream.settling_since_s = None
            stream.fed_at_s = telemetry.t_s
            self._record(run, "info", "resumed at the end: settling on the last setpoint", {})
            return
        here = np.asarray(telemetry.reference_position_mm)
        try:
            rest = stream.program.remainder(stream.last_offset, here, self.robot, run.plan.mission)
            self._open(run, rest)
        except (ConflictError, DriveError) as exc:
            self._end(run, R.FAULTED, f"cannot resume: {exc.detail}", Closing.RELEASE)
            return
        run.resume_pending = False
        if rest.pieces and rest.pieces[0].kind == "rejoin":
            leg = rest.pieces[0].plan
            self._record(
                run,
                "info",
                f"rejoining the path: {leg.segments[0].length_mm:.1f} mm to the end of the "
                "interrupted segment",
                {"rejoin_mm": leg.segments[0].length_mm},
            )

    def _log_unowned(self, events: list[DriveEvent]) -> None:
        for event in events:
            log.info("drive (no run): %s", event.message)

    def _absorb(self, chunk: Chunk, run: _Run | None) -> None:
        trace, telemetry = chunk.trace, chunk.trace.telemetry
        self._starved = (chunk.underrun_ticks, chunk.starved_s)
        if run is None:
            self._log_unowned(trace.events)
            if self._disable_at_rest and telemetry.at_rest and self._active is None:
                self.drive.disable()
                self._disable_at_rest = False
            return
        self._run_ticks += 1
        self._max_tick_lag_s = max(self._max_tick_lag_s, chunk.lag_s)
        if chunk.stream_id == run.stream.stream_id:
            run.stream.ended = chunk.stream_ended  # all of it is in the drive
        dry = int(np.count_nonzero(trace.motion == Motion.EXTRAPOLATE))  # the buffer ran dry
        self._underrun_cycles += dry
        for event in trace.events:
            kind = "fault" if "fault" in event.data else "drive"
            self._record(
                run, kind, event.message, {"drive_event": event.kind, **event.data}, event.t_s
            )
        self._absorb_samples(run, trace)
        self._advance(run, telemetry)

    def _absorb_samples(self, run: _Run, trace: DriveTrace) -> None:
        """Progress, captures and decimated telemetry from the cycles of one sync."""
        k, stream, recording = trace.cycles, run.stream, run.recording
        streamed, offsets = stream.offsets(trace.sequence)
        phase = np.full(k, "hold", dtype=object)
        sample = np.full(k, -1, dtype=np.int64)
        target = trace.reference_position_mm.copy()
        if streamed.any():
            rows = np.flatnonzero(streamed)
            stream.ran(int(offsets[rows[-1]]), float(trace.t_s[rows[-1]]))
            index, samples = stream.program.locate(offsets[rows])
            for i in np.unique(index).tolist():
                piece = stream.program.pieces[i]
                mine = rows[index == i]
                picked = samples[index == i]
                phase[mine] = piece.kind
                target[mine] = piece.plan.position_mm[picked]
                if piece.kind == "mission":
                    sample[mine] = picked
        phase[~streamed] = trace.motion[~streamed]  # hold, ramp, extrapolate or brake
        mission_rows = np.flatnonzero(sample >= 0)
        if mission_rows.size:
            recording.ran_samples(sample[mission_rows])
            pending = recording.pending_captures()
            for row in mission_rows[np.isin(sample[mission_rows], pending)].tolist():
                self._capture(run, trace, row, int(sample[row]))
        if self.cameras is not None:  # the open exposure windows take this sync's poses
            self.cameras.observe(run.run_id, trace)
        decimate = max(1, round(trace.telemetry.control_rate_hz / self.telemetry_rate_hz))
        keep = np.flatnonzero(trace.cycle % decimate == 0)
        numbers = np.column_stack(
            [
                trace.position_mm,
                target,
                trace.cable_length_mm,
                trace.setpoint_mm,
                trace.tension_n,
                trace.following_error_mm,
            ]
        )[keep]
        numbers[~np.isfinite(numbers)] = np.nan  # SQLite stores NaN as NULL
        rows_out = [
            (t, str(ph), None if s < 0 else s, str(st), *values)
            for t, ph, s, st, values in zip(
                (trace.t_s[keep] - recording.t0_s).tolist(),
                phase[keep].tolist(),
                sample[keep].tolist(),
                trace.state[keep].tolist(),
                numbers.tolist(),
                strict=True,
            )
        ]
        last = trace.position_mm[-1]
        last_xy = None if not np.isfinite(last).all() else (float(last[0]), float(last[1]))
        if last_xy is None:
            drive_xy = trace.drive_position_mm[-1]
            last_xy = (float(drive_xy[0]), float(drive_xy[1]))
        self.store.add_telemetry(run.run_id, rows_out, recording.progress, last_xy)

    def _capture(self, run: _Run, trace: DriveTrace, row: int, sample: int) -> None:
        """The camera's shot at a dwell: where the sensors say the platform is."""
        defect = run.recording.take_capture(sample)
        if defect is None:
            return
        measured = _xy(trace.position_mm[row])
        target = defect["target_mm"]
        error = None if measured is None else math.dist(measured, target)
        t_s = float(trace.t_s[row] - run.recording.t0_s)
        words = "no position (sensors)" if error is None else f"{error:.2f} mm from the target"
        self._record(
            run,
            "capture",
            f"capture at {defect['label']}: arrived, {words}; the picture once still",
            {
                "waypoint": defect["waypoint"],
                "label": defect["label"],
                "target_mm": target,
                "measured_mm": measured,
                "error_mm": error,
                "t_s": t_s,
                "sample": sample,
            },
            trace.t_s[row],
        )
        if self.cameras is not None:  # the picture: rendered in a worker, never here
            self.cameras.expose(run.run_id, defect, trace, row)

    def _advance(self, run: _Run, telemetry: DriveTelemetry) -> None:
        """End the run when the drive says so, complete it, or release the drive."""
        if run.state in (R.RUNNING, R.PAUSED):
            if telemetry.state is not DriveState.OPERATION_ENABLED:
                self._end(run, R.FAULTED, _drive_trouble(telemetry), Closing.RELEASE)
            elif (
                run.state is R.RUNNING
                and not run.resume_pending
                and run.stream.at_end
                and telemetry.motion is Motion.HOLD
            ):
                if run.stream.settling_since_s is None:
                    run.stream.settling_since_s = telemetry.t_s
                settled = telemetry.at_rest and max(map(abs, telemetry.following_error_mm)) < (
                    self.settle_mm
                )
                waited_s = telemetry.t_s - run.stream.settling_since_s
                if settled or waited_s >= self.settle_timeout_s:
                    self._complete(run, telemetry)
            elif (
                run.state is R.RUNNING
                and not run.resume_pending
                and telemetry.t_s - run.stream.fed_at_s > self.stall_timeout_s
            ):
                reason = (
                    f"the drive ran none of the setpoints sent to it for "
                    f"{self.stall_timeout_s:g} s (its reference: {telemetry.motion}): "
                    "the setpoint stream is not reaching it"
                )
                self._stop_run(run, R.FAULTED, reason, closing=Closing.RELEASE)
        # Released only once the drive has settled: at rest, and past its fault reaction
        # (it reports 'fault' a cycle after the ramp; idle, the simulated one never would).
        settled = telemetry.at_rest and telemetry.state is not DriveState.FAULT_REACTION_ACTIVE
        at_rest = settled or telemetry.state not in POWERED
        if run.state not in ACTIVE_STATES and run.closing is not None and at_rest:
            if run.closing is Closing.DISABLE:
                self.drive.disable()
                self._record(run, "drive", "at rest: drive disabled", {})
            else:  # a client that saw the run end (``stopping``) learns that it may go on
                self._record(run, "drive", "at rest: the drive is free for the next run", {})
            self._release()

    def _complete(self, run: _Run, telemetry: DriveTelemetry) -> None:
        run.recording.complete()
        end = run.plan.position_mm[-1]
        reached = None if telemetry.position_mm is None else list(telemetry.position_mm)
        error = None if reached is None else math.dist(reached, end)
        words = "unknown" if error is None else f"{error:.2f} mm"
        self._end(run, R.COMPLETED, f"completed: final position error {words}", Closing.RELEASE)
        self._record(
            run,
            "info",
            "final position",
            {"target_mm": _xy(end), "reached_mm": reached, "error_mm": error},
        )

    def _stop_run(
        self, run: _Run, state: RunState, reason: str, closing: Closing = Closing.DISABLE
    ) -> None:
        if run.state is R.QUEUED:
            self._end(run, state, f"{reason} before it started", None)
            self._release()
            return
        self.link.close_stream()
        self.drive.quick_stop(reason)
        self._end(run, state, reason, closing)

    def _shutdown(self) -> None:
        """The console is stopping: stop an active run along the path and record it."""
        with self._lock:
            run = self._active
            if run is None:
                return
            if run.state in ACTIVE_STATES:
                self._stop_run(run, R.INTERRUPTED, "the console stopped during the run")
        for _ in range(500):  # a few seconds of ticks at most, to come to rest and disable
            with self._lock:
                if self._active is None:
                    return
            if self.clock == "realtime":
                time.sleep(self.tick_s)
            self._tick(idle_sync=True)

    # --- recording -------------------------------------------------------------------

    def _set_state(self, run: _Run, state: RunState, reason: str) -> None:
        previous = run.state
        run.state = state
        run.reason = reason
        self.store.update_run(run.info())
        self._record(run, "state", reason, {"previous": str(previous), "state": str(state)})

    def _end(self, run: _Run, state: RunState, reason: str, closing: Closing | None) -> None:
        run.ended_at = utc_now()
        run.closing = closing
        self._set_state(run, state, reason)

    def _release(self) -> None:
        if self.cameras is not None and self._active is not None:
            self.cameras.run_ended(self._active.run_id)
        self._active = None
        with contextlib.suppress(DriveLinkLostError):  # a lost link has no stream left
            self.link.close_stream()  # the run's stream, if its end left one open
        self._changed.notify_all()

    def _record(
        self,
        run: _Run,
        kind: str,
        message: str,
        data: dict[str, Any],
        drive_t_s: float | None = None,
    ) -> None:
        t_s = None
        if run.started_at is not None:
            t_s = float(
                (drive_t_s if drive_t_s is not None else self.drive.telemetry().t_s)
                - run.recording.t0_s
            )
        self.store.add_event(run.run_id, kind, message, data, t_s)


def _drive_trouble(telemetry: DriveTelemetry) -> str:
    if telemetry.fault is not None:
        return f"drive fault {telemetry.fault.code}: {telemetry.fault.message}"
    if telemetry.stop_reason:
        return f"drive quick stop: {telemetry.stop_reason}"
    return f"the drive left operation_enabled during the run (now {telemetry.state})"


def _defects(plan: Plan) -> list[dict[str, Any]]:
    """Waypoints with a dwell: the dispatcher records the arrival, and the camera takes the
    picture once the platform is still (app/runs/settle_watch.py)."""
    out = []
    for j, wp in enumerate(plan.waypoints):
        if wp.dwell_s <= 0:
            continue
        out.append(
            {
                "waypoint": j,
                "label": wp.label or f"waypoint {j + 1}",
                "target_mm": list(wp.frame_mm),
                "dwell_s": float(wp.dwell_s),
                # The dwell's first held sample: a rejoin after a pause ends on the arrival
                # sample itself (app/runs/program.py), the mission goes on after it.
                "sample": min(int(plan.arrival_sample[j]) + 1, int(plan.departure_sample[j])),
                **defect_address(plan, j),  # both forms: frame x/y and wall, tube, elevation
                **predicted_settle(plan, j),  # the plan's settle_s and lowest mode there
            }
        )
    return out
