"""The live feed: the drive and run state polled from the dispatcher at 25 Hz.

``LiveState.from_snapshot`` reads the dispatcher's typed ``Snapshot`` (the drive's
telemetry and the current run, app/runs/snapshot.py) into one small value; ``LiveFeed``
polls it on a thread and hands each state to a callback, which moves the platform and
cables in the scene.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace

from app.drive.protocol import DriveTelemetry
from app.runs.snapshot import Snapshot

log = logging.getLogger("cdpr.scene")

POLL_RATE_HZ = 25.0
TERMINAL_RUN_STATES = frozenset({"completed", "aborted", "faulted", "interrupted"})


def _finite_pair(pair: tuple[float, float] | None) -> tuple[float, float] | None:
    if pair is None or not all(math.isfinite(v) for v in pair):
        return None
    return (float(pair[0]), float(pair[1]))


def _finite_all(values: tuple[float, ...]) -> tuple[float, ...] | None:
    return values if all(math.isfinite(v) for v in values) else None


@dataclass(frozen=True)
class LiveState:
    """What the scene shows of the drive and the run at one instant."""

    drive_state: str = "unknown"
    homed: bool = False
    position_mm: tuple[float, float] | None = None
    cable_length_mm: tuple[float, ...] | None = None
    tension_n: tuple[float, ...] | None = None
    fault: str | None = None
    run_id: str | None = None
    run_state: str | None = None
    progress: float | None = None  # 0..1
    mission_name: str | None = None
    plan_id: str | None = None
    t_s: float | None = None
    run_created_at: str | None = None
    run_stopping: bool = False  # ended, but the platform is still coming to rest
    estop_latched_at: str | None = None  # an emergency stop not yet acknowledged
    phase: str | None = None  # "approach" while the leg to the plan's start runs

    @classmethod
    def from_snapshot(cls, snap: Snapshot | DriveTelemetry) -> LiveState:
        """The dispatcher's snapshot, or (with no dispatcher) the drive's telemetry alone."""
        drive = snap.drive if isinstance(snap, Snapshot) else snap
        # The sensors' pose; where they meet none, the winch encoders'.
        position = _finite_pair(drive.position_mm) or _finite_pair(drive.drive_position_mm)
        fault = drive.fault
        live = cls(
            drive_state=str(drive.state),
            homed=drive.homed,
            position_mm=position,
            cable_length_mm=_finite_all(drive.cable_length_mm),
            tension_n=_finite_all(drive.tension_n),
            fault=None if fault is None else fault.message or str(fault.code),
            t_s=drive.t_s if math.isfinite(drive.t_s) else None,
        )
        if not isinstance(snap, Snapshot):
            return live
        run = snap.run
        return replace(
            live,
            estop_latched_at=snap.estop_latched_at,
            run_id=None if run is None else run.run_id,
            run_state=None if run is None else str(run.state),
            progress=None if run is None else min(max(run.progress, 0.0), 1.0),
            mission_name=None if run is None else run.mission_name,
            plan_id=None if run is None else run.plan_id,
            run_created_at=None if run is None else run.created_at,
            run_stopping=False if run is None else run.stopping,
        )

    @property
    def run_active(self) -> bool:
        return self.run_id is not None and self.run_state not in TERMINAL_RUN_STATES


class LiveFeed:
    """Polls ``read()`` at POLL_RATE_HZ on a thread; calls ``on_state`` with each LiveState."""

    def __init__(
        self,
        read: Callable[[], Snapshot | DriveTelemetry | None],
        on_state: Callable[[LiveState], None],
        rate_hz: float = POLL_RATE_HZ,
    ) -> None:
        self._read = read
        self._on_state = on_state
        self._period_s = 1.0 / rate_hz
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.last: LiveState = LiveState()
        self._failures = 0

    def poll_once(self) -> LiveState | None:
        try:
            snap = self._read()
        except Exception as exc:  # the feed must outlive a bad sample; say so once
            self._failures += 1
            if self._failures == 1:
                log.warning("live feed: reading the drive failed: %s", exc)
            return None
        self._failures = 0
        if snap is None:
            return None
        state = LiveState.from_snapshot(snap)
        self.last = state
        self._on_state(state)
        return state

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="scene-live-feed", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def _run(self) -> None:
        while not self._stop.wait(self._period_s):
            try:
                self.poll_once()
            except Exception:  # a bug in a view update must not stop the feed
                log.exception("live feed: showing the drive state failed")
