"""The live feed: the drive and run state polled from the dispatcher at 25 Hz.

``LiveState.from_snapshot`` reads the dispatcher's ``snapshot()`` dict (the drive's
telemetry and the current run) into one small value; ``LiveFeed`` polls it on a thread
and hands each state to a callback, which moves the platform and cables in the scene.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

log = logging.getLogger("cdpr.scene")

POLL_RATE_HZ = 25.0
TERMINAL_RUN_STATES = frozenset({"completed", "aborted", "faulted", "interrupted"})


def _get(data: Mapping[str, Any], *paths: str) -> Any:
    """The first value found at any of the dotted ``paths`` (``drive.state``), else None."""
    for path in paths:
        node: Any = data
        for key in path.split("."):
            if not isinstance(node, Mapping) or key not in node:
                node = None
                break
            node = node[key]
        if node is not None:
            return node
    return None


def _finite(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _quad(value: Any, names: tuple[str, ...]) -> tuple[float, ...] | None:
    if isinstance(value, Mapping):
        value = [value.get(n) for n in names]
    if not isinstance(value, list | tuple) or len(value) != len(names):
        return None
    numbers = tuple(_finite(v) for v in value)
    return None if any(v is None for v in numbers) else numbers  # type: ignore[return-value]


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
    def from_snapshot(cls, snap: Mapping[str, Any]) -> LiveState:
        x = _finite(_get(snap, "x_mm", "drive.x_mm", "position_mm.x", "telemetry.x_mm"))
        y = _finite(_get(snap, "y_mm", "drive.y_mm", "position_mm.y", "telemetry.y_mm"))
        if x is None or y is None:  # the sensors meet no pose: fall back on the encoders
            pair = _quad(
                _get(snap, "position_mm", "drive.drive_position_mm", "drive.position_mm"),
                ("x", "y"),
            )
            x, y = pair if pair is not None else (None, None)
        fault = _get(snap, "fault", "drive.fault", "telemetry.fault")
        if isinstance(fault, Mapping):
            fault = fault.get("message") or fault.get("code")
        progress = _finite(_get(snap, "run.progress", "progress", "run_progress"))
        return cls(
            drive_state=str(
                _get(snap, "drive_state", "drive.state", "telemetry.state", "state") or "unknown"
            ),
            homed=bool(_get(snap, "homed", "drive.homed", "telemetry.homed")),
            position_mm=None if x is None or y is None else (x, y),
            cable_length_mm=_quad(
                _get(snap, "cable_length_mm", "drive.cable_length_mm", "telemetry.cable_length_mm"),
                ("L1", "L2", "L3", "L4"),
            ),
            tension_n=_quad(
                _get(snap, "tension_n", "drive.tension_n", "telemetry.tension_n"), ("T2", "T3")
            ),
            fault=None if fault is None else str(fault),
            run_id=_str_or_none(_get(snap, "run.run_id", "run_id")),
            run_state=_str_or_none(_get(snap, "run.state", "run_state")),
            progress=None if progress is None else min(max(progress, 0.0), 1.0),
            mission_name=_str_or_none(_get(snap, "run.mission_name", "mission_name")),
            plan_id=_str_or_none(_get(snap, "run.plan_id", "plan_id")),
            t_s=_finite(_get(snap, "t_s", "drive.t_s", "telemetry.t_s")),
            run_created_at=_str_or_none(_get(snap, "run.created_at")),
            run_stopping=bool(_get(snap, "run.stopping")),
            estop_latched_at=_str_or_none(_get(snap, "estop_latched_at")),
        )

    @property
    def run_active(self) -> bool:
        return self.run_id is not None and self.run_state not in TERMINAL_RUN_STATES


def _str_or_none(value: Any) -> str | None:
    return None if value is None else str(value)


class LiveFeed:
    """Polls ``read()`` at POLL_RATE_HZ on a thread; calls ``on_state`` with each LiveState."""

    def __init__(
        self,
        read: Callable[[], Mapping[str, Any] | None],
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
