"""Animating a plan: where the platform and its cables are at time t, and the play clock.

``PlanTrack`` reads a plan's samples (one per control cycle) at any time. ``Player`` keeps
the scrubber's time and advances it at 1x, 4x or 16x real time; its ``step`` is the whole
logic, and a small thread calls it about 30 times a second while playing.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from cdpr_core import Plan

Array = NDArray[np.float64]

SPEEDS: dict[str, float] = {"1x": 1.0, "4x": 4.0, "16x": 16.0}
FRAME_RATE_HZ = 30.0


class Track(Protocol):
    """Anything the scrubber can animate: a duration and a position at each time."""

    @property
    def duration_s(self) -> float: ...

    def position_at(self, t_s: float) -> Array: ...


class PlanTrack:
    """A plan's platform position and cable lengths by time."""

    def __init__(self, plan: Plan) -> None:
        self.plan_id = plan.plan_id
        self.rate_hz = plan.control_rate_hz
        self.duration_s = plan.duration_s
        self.position_mm = plan.position_mm
        self.cable_length_mm = plan.cable_length_mm
        self.segment_index = plan.segment_index

    def index_at(self, t_s: float) -> int:
        if not math.isfinite(t_s):
            t_s = 0.0
        last = self.position_mm.shape[0] - 1
        return int(min(max(round(t_s * self.rate_hz), 0), last))

    def position_at(self, t_s: float) -> Array:
        """Platform position (2,) mm at time t_s (clamped to the plan)."""
        position_mm: Array = self.position_mm[self.index_at(t_s)]
        return position_mm

    def lengths_at(self, t_s: float) -> Array:
        """Cable lengths L1..L4 (4,) mm at time t_s."""
        lengths_mm: Array = self.cable_length_mm[self.index_at(t_s)]
        return lengths_mm


class MeasuredTrack:
    """A run's measured positions (N, 2) mm at times t_s (N,) s from 0, linearly between."""

    def __init__(self, t_s: Array, points_mm: Array) -> None:
        self.t_s = np.asarray(t_s, dtype=np.float64)
        self.points_mm = np.asarray(points_mm, dtype=np.float64).reshape(-1, 2)
        if self.t_s.shape[0] != self.points_mm.shape[0] or self.t_s.shape[0] == 0:
            raise ValueError("a measured track needs as many times as positions, at least one")
        self.duration_s = float(self.t_s[-1] - self.t_s[0])

    def position_at(self, t_s: float) -> Array:
        t = self.t_s[0] + (t_s if math.isfinite(t_s) else 0.0)
        return np.array(
            [
                np.interp(t, self.t_s, self.points_mm[:, 0]),
                np.interp(t, self.t_s, self.points_mm[:, 1]),
            ]
        )


class Player:
    """The scrubber's clock: time in [0, duration], playing or paused, at a speed factor.

    ``on_frame(t_s)`` is called with every new time, from ``step``/``seek`` callers' threads.
    """

    def __init__(self, on_frame: Callable[[float], None]) -> None:
        self._on_frame = on_frame
        self._lock = threading.Lock()
        self.duration_s = 0.0
        self.t_s = 0.0
        self.speed = 1.0
        self.playing = False
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def load(self, duration_s: float) -> None:
        with self._lock:
            self.duration_s = max(0.0, float(duration_s))
            self.t_s = 0.0
            self.playing = False
        self._on_frame(0.0)

    def set_speed(self, name: str) -> None:
        if name not in SPEEDS:
            raise ValueError(f"unknown speed '{name}': choose one of {', '.join(SPEEDS)}")
        with self._lock:
            self.speed = SPEEDS[name]

    def seek(self, t_s: float) -> float:
        if not math.isfinite(t_s):
            raise ValueError(f"the time must be a finite number of seconds, got {t_s}")
        with self._lock:
            self.t_s = min(max(float(t_s), 0.0), self.duration_s)
            t = self.t_s
        self._on_frame(t)
        return t

    def play(self) -> None:
        with self._lock:
            if self.duration_s <= 0:
                return
            if self.t_s >= self.duration_s:
                self.t_s = 0.0  # play again from the start
            self.playing = True

    def pause(self) -> None:
        with self._lock:
            self.playing = False

    def step(self, elapsed_s: float) -> float | None:
        """Advance by ``elapsed_s`` of real time; the new time, or None when paused."""
        with self._lock:
            if not self.playing:
                return None
            self.t_s = min(self.t_s + elapsed_s * self.speed, self.duration_s)
            if self.t_s >= self.duration_s:
                self.playing = False
            t = self.t_s
        self._on_frame(t)
        return t

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="scene-player", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(1.0 / FRAME_RATE_HZ):
            now = time.monotonic()
            self.step(now - last)
            last = now


def decimation(n_samples: int, max_points: int) -> NDArray[np.int64]:
    """Indices of at most ``max_points`` samples spread over n, always with the last one."""
    step = max(1, math.ceil(n_samples / max(max_points - 1, 1)))
    idx = np.arange(0, n_samples, step, dtype=np.int64)
    if idx.size == 0 or idx[-1] != n_samples - 1:
        idx = np.append(idx, n_samples - 1)
    return idx
