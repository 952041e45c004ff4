"""What the live feed does with each drive and run state: move the real platform and its
cables, grow the measured path, update the status and the run's events, and tell every
operator about drive faults and run endings, in words.

``RunWatch`` is fed ``LiveState`` values by ``app.scene.live.LiveFeed`` at 25 Hz. It sends
the clients only what changed, so an idle scene costs them nothing to render.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from app.drive.protocol import Drive, DriveTelemetry
from app.errors import AppError
from app.runs.dispatcher import Dispatcher
from app.runs.snapshot import Snapshot
from app.scene.live import LiveState
from app.scene.panel import ControlPanel
from app.scene.summary import events_md, live_md, run_label, status_html
from app.scene.view import WallView

TRAIL_PERIOD_S = 0.2  # the measured path is redrawn at 5 Hz; the platform moves at 25 Hz
TRAIL_STEP_MM = 1.0  # a new point of the measured path once the platform moved this far
EVENTS_PERIOD_S = 1.0
LISTS_PERIOD_S = 5.0
MAX_TRAIL_POINTS = 20_000

TellAll = Callable[..., None]  # (title, body, colour, notify=False)


class RunWatch:
    """The live feed's effects on the scene (see the module docstring)."""

    def __init__(
        self,
        dispatcher: Dispatcher | None,
        drive: Drive | None,
        view: WallView,
        panel: ControlPanel,
        tell_all: TellAll,
        draft_name: Callable[[], str],
        refresh_lists: Callable[[], None],
    ) -> None:
        # None: a scene shown without a run store (only the drive's own telemetry).
        self._dispatcher = dispatcher
        self._drive = drive
        self._view = view
        self._panel = panel
        self._tell_all = tell_all
        self._draft_name = draft_name
        self._refresh_lists = refresh_lists
        self._lock = threading.Lock()
        self._trail: list[tuple[float, float]] = []
        self._trail_run: str | None = None
        self._active_run: str | None = None
        self._trail_drawn_at = 0.0
        self._trail_drawn: tuple[Any, ...] = ()
        self._watched_runs: set[str] = set()
        self._told_run: str | None = None  # its end is told; the snapshot may still show it
        self._shown: tuple[Any, ...] = ()
        self._last_position: tuple[float, float] | None = None
        self._last_fault: str | None = None
        self._last_run: tuple[str | None, str | None] = (None, None)
        self._events_at = 0.0
        self._lists_at = time.monotonic()
        self._approach: dict[str, bool] = {}  # run id -> whether it starts with an approach

    def read(self) -> Snapshot | DriveTelemetry | None:
        """The dispatcher's snapshot (or, without one, the drive's telemetry)."""
        dispatcher = self._dispatcher
        if dispatcher is not None:
            snapshot: Snapshot = dispatcher.snapshot()
            return snapshot
        drive = self._drive
        if drive is None:
            return None
        telemetry: DriveTelemetry = drive.telemetry()
        return telemetry

    @property
    def trail_points(self) -> int:
        with self._lock:
            return len(self._trail)

    def forget_ended_trail(self) -> None:
        """Drop the measured path of a run that has ended (an active run's stays drawn)."""
        with self._lock:
            if self._trail_run is not None and self._trail_run == self._active_run:
                return
            self._trail, self._trail_drawn = [], ()
            self._trail_drawn_at = 0.0
        self._view.show_measured_path(np.zeros((0, 2)))

    def with_phase(self, live: LiveState) -> LiveState:
        """``live`` with phase "approach" while the leg to the plan's start runs: the run is
        running, its mission has not begun (progress 0) and its queued event names an
        approach. (The dispatcher's snapshot does not carry the phase itself.)"""
        run_id = live.run_id
        if run_id is None or live.run_state != "running" or (live.progress or 0.0) > 0.0:
            return live
        approach = self._approach.get(run_id)
        if approach is None and self._dispatcher is not None:
            try:
                events = self._dispatcher.events(run_id)
            except AppError:
                events = []
            approach = any(
                float((e.get("data") or {}).get("approach_mm") or 0.0) > 0.0 for e in events
            )
            self._approach[run_id] = approach
        return replace(live, phase="approach") if approach else live

    def watch(self, run_id: str) -> None:
        """A run was dispatched here: start its measured path, tell its end however short."""
        with self._lock:
            self._trail, self._trail_run = [], run_id
            self._watched_runs.add(run_id)

    def show(self, live: LiveState) -> None:
        with self._lock:
            self._active_run = live.run_id if live.run_active else None
        if live.position_mm is not None and live.position_mm != self._last_position:
            self._last_position = live.position_mm
            self._view.show_live(live.position_mm, live.fault)
        self._update_trail(live)
        progress = None if live.progress is None else round(live.progress, 3)
        where = None if live.position_mm is None else tuple(round(v) for v in live.position_mm)
        shown = (live.drive_state, live.homed, live.fault, live.run_id, live.run_state,
                 progress, where, self._draft_name(), live.phase, live.estop_latched_at,
                 live.run_stopping)  # fmt: skip
        if shown != self._shown:
            self._shown = shown
            self._panel.show_live(
                status_html(live), live_md(live, self._draft_name()), live.progress
            )
        self._tell_changes(live)

    def _update_trail(self, live: LiveState) -> None:
        with self._lock:
            if live.run_id is not None and live.run_id != self._trail_run:
                self._trail, self._trail_run = [], live.run_id
            here = live.position_mm
            if live.run_active and here is not None:
                last = self._trail[-1] if self._trail else None
                if last is None or np.hypot(here[0] - last[0], here[1] - last[1]) >= TRAIL_STEP_MM:
                    self._trail.append(here)
                    del self._trail[:-MAX_TRAIL_POINTS]
            now = time.monotonic()
            drawn = (self._trail_run, len(self._trail), self._trail[-1] if self._trail else None)
            if drawn == self._trail_drawn or now - self._trail_drawn_at < TRAIL_PERIOD_S:
                return  # unchanged: send nothing, so idle clients need not render
            self._trail_drawn, self._trail_drawn_at = drawn, now
            trail = np.array(self._trail).reshape(-1, 2)
        self._view.show_measured_path(trail)

    def _tell_changes(self, live: LiveState) -> None:
        if live.fault != self._last_fault:
            if live.fault:
                self._tell_all("Drive fault", live.fault, "red", notify=True)
            self._last_fault = live.fault
        with self._lock:
            if live.run_id is not None and live.run_id != self._told_run:
                self._watched_runs.add(live.run_id)
            watched = list(self._watched_runs)
        ended = [r for r in watched if r != live.run_id or not live.run_active]
        for run_id in ended:  # also runs too short to be seen running between two polls
            if self._tell_run_end(run_id):
                with self._lock:
                    self._watched_runs.discard(run_id)
                    self._told_run = run_id
                self._refresh_lists()
        run = (live.run_id, live.run_state)
        now = time.monotonic()
        changed = run != self._last_run
        self._last_run = run
        if changed or ended or (live.run_active and now - self._events_at >= EVENTS_PERIOD_S):
            self._events_at = now
            self._show_events(live.run_id or self._trail_run)
        if now - self._lists_at >= LISTS_PERIOD_S:  # missions saved over REST show up here
            self._lists_at = now
            self._refresh_lists()

    def _tell_run_end(self, run_id: str) -> bool:
        """Tell everyone how ``run_id`` ended; False while it is still active."""
        if self._dispatcher is None:
            return True
        try:
            info = self._dispatcher.get_run(run_id)
        except AppError:
            return True
        if info.active:
            return False
        colour = "green" if str(info.state) == "completed" else "red"
        reason = f": {info.reason}" if info.reason else ""
        label = run_label(run_id, info.mission_name, getattr(info, "created_at", None))
        self._tell_all(f"Run {info.state}", f"run {label}{reason}", colour)
        return True

    def _show_events(self, run_id: str | None) -> None:
        events: list[dict[str, Any]] = []
        label: str | None = None
        if run_id is not None and self._dispatcher is not None:
            try:
                events = self._dispatcher.events(run_id)
                info = self._dispatcher.get_run(run_id)
                label = run_label(run_id, info.mission_name, getattr(info, "created_at", None))
            except AppError:
                events = []
        if run_id is not None and label is None:
            label = run_label(run_id, None, None)
        self._panel.show_events(events_md(label, events))
