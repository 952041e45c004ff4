"""The position reference the winches follow, cycle by cycle: streamed setpoints, or the
drive's own motion when the stream is cut or a stop is asked for.

Modes (``app.drive.motion.Motion``; ``brake`` is the drive's own, never the reference's):

    hold         the last reference, held (no stream, or the stream ended)
    stream       setpoints from the feeder's buffer, one per cycle
    extrapolate  the buffer ran dry while a stream was open: continue along the current
                 straight line for up to the stream timeout (never faster, still slowing if
                 it was); setpoints arriving late are dropped for the cycles they missed
    ramp         a stop: decelerate to rest along the current straight line at a given
                 deceleration, then hold

Every segment of a plan is a straight line, so continuing or stopping along the current
direction of motion is moving along the path. A stop from speed v at deceleration a covers
v^2 / (2 a); it stays on the segment as long as a is at least the plan's own deceleration,
which the dispatcher makes sure of.

Mode changes happen only between chunks: ``cycles_left`` tells the drive how many cycles it
may take before the mode can change, so every chunk is of one mode.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from app.drive.motion import Motion
from cdpr_core import RobotConfig, cable_lengths_mm, forward_kinematics

Array = NDArray[np.float64]
UNBOUNDED = 1 << 30
_AT_REST_MM_S = 1e-6


class ReferenceGenerator:
    """Produces the (L2, L3) reference per cycle; ``peek`` then ``commit`` so that a chunk cut
    short by a fault consumes only the cycles it ran."""

    def __init__(self, robot: RobotConfig, ts_s: float, hold_mm: Array, timeout_cycles: int):
        self.robot = robot
        self.ts_s = ts_s
        self.timeout_cycles = timeout_cycles
        self.mode: Motion = Motion.HOLD
        self.armed = False  # a stream is open: an empty buffer is an underrun, not the end
        self.received = 0  # setpoints accepted since creation (their sequence numbers)
        self._buffer = np.empty((0, 2))
        self._read = 0
        self._first_seq = 0  # sequence number of self._buffer[0]
        self._track = np.empty((0, 2))  # extrapolation or ramp
        self._track_read = 0
        self._starved = 0  # cycles run dry in a row (the timeout counts these)
        self._missed = 0  # setpoints that will arrive late and must be dropped
        self.history = np.repeat(np.asarray(hold_mm, dtype=np.float64)[None, :], 3, axis=0)

    # --- the feeder's side -------------------------------------------------------------

    @property
    def buffered(self) -> int:
        return self._buffer.shape[0] - self._read

    def stream(self, setpoints_mm: Array) -> None:
        """Append setpoints (k, 2); a stream is open until ``end_stream``."""
        new = np.asarray(setpoints_mm, dtype=np.float64).reshape(-1, 2)
        first = self.received
        self.received += new.shape[0]
        if self.mode is Motion.EXTRAPOLATE:  # late frames: drop those meant for cycles already past
            late = min(self._missed, new.shape[0])
            self._missed -= late
            new = new[late:]
            first += late
        remaining = self._buffer[self._read :]
        self._first_seq = first - remaining.shape[0]
        self._buffer = np.vstack([remaining, new]) if remaining.size else new
        self._read = 0
        self.armed = True
        if self.mode in (Motion.HOLD, Motion.EXTRAPOLATE) and self.buffered:
            self.mode = Motion.STREAM
            self._starved = self._missed = 0

    def end_stream(self) -> None:
        """No more setpoints will come: an empty buffer now means hold, not underrun."""
        self.armed = False

    def discard(self) -> None:
        """Drop the buffer and close the stream (a stop takes over)."""
        self._buffer = np.empty((0, 2))
        self._read = 0
        self.armed = False
        self._starved = self._missed = 0

    # --- the drive's side --------------------------------------------------------------

    def hold(self, at_mm: Array | None = None) -> None:
        """Hold at ``at_mm`` (or the current reference); drops the stream."""
        self.discard()
        self.mode = Motion.HOLD
        if at_mm is not None:
            self.history = np.repeat(np.asarray(at_mm, dtype=np.float64)[None, :], 3, axis=0)

    def ramp_to_rest(self, decel_mm_s2: float) -> float:
        """Stop along the current line at ``decel_mm_s2``; returns the stopping distance, mm."""
        self.discard()
        p0, direction, speed, _ = self._motion()
        if speed <= _AT_REST_MM_S:
            self.mode = Motion.HOLD
            return 0.0
        cycles = max(1, math.ceil(speed / decel_mm_s2 / self.ts_s - 1e-9))
        t = np.arange(1, cycles + 1) * self.ts_s
        t_stop = speed / decel_mm_s2
        s = np.where(t < t_stop, speed * t - 0.5 * decel_mm_s2 * t**2, speed**2 / (2 * decel_mm_s2))
        self._set_track(p0, direction, s, Motion.RAMP)
        return float(s[-1])

    def cycles_left(self) -> int:
        """Cycles the current mode lasts at least (after ``update_mode``), >= 1."""
        if self.mode is Motion.STREAM:
            return max(1, self.buffered)
        if self.mode is Motion.EXTRAPOLATE:
            return max(1, self.timeout_cycles - self._starved)
        if self.mode is Motion.RAMP:
            return max(1, self._track.shape[0] - self._track_read)
        return UNBOUNDED

    def update_mode(self) -> str | None:
        """Switch mode where the current one ran out; returns "underrun", "stream_lost" or
        "ramp_done" when that happened, else None."""
        if self.mode is Motion.STREAM and self.buffered == 0:
            if not self.armed:
                self.mode = Motion.HOLD
                return None
            self._start_extrapolation()
            return "underrun"
        if self.mode is Motion.EXTRAPOLATE and self._starved >= self.timeout_cycles:
            return "stream_lost"
        if self.mode is Motion.RAMP and self._track_read >= self._track.shape[0]:
            self.mode = Motion.HOLD
            return "ramp_done"
        return None

    def peek(self, cycles: int) -> tuple[Array, NDArray[np.int64]]:
        """The next ``cycles`` references (cycles, 2) and the sequence number of the streamed
        setpoint each one is (-1 where the drive made it up), without consuming them."""
        none = np.full(cycles, -1, dtype=np.int64)
        if self.mode is Motion.STREAM:
            rows = self._buffer[self._read : self._read + cycles]
            seq = self._first_seq + self._read + np.arange(rows.shape[0], dtype=np.int64)
            return rows, seq
        if self.mode in (Motion.EXTRAPOLATE, Motion.RAMP):
            rows = self._track[self._track_read : self._track_read + cycles]
            if rows.shape[0] < cycles:
                rows = np.vstack([rows, np.repeat(self._track[-1:], cycles - rows.shape[0], 0)])
            return rows, none
        return np.repeat(self.history[-1:], cycles, axis=0), none

    def commit(self, references_mm: Array) -> None:
        """Consume the first ``len(references_mm)`` cycles of the last ``peek``."""
        n = references_mm.shape[0]
        if n == 0:
            return
        if self.mode is Motion.STREAM:
            self._read += n
        elif self.mode is Motion.EXTRAPOLATE:
            self._track_read += n
            self._starved += n
            self._missed += n
        elif self.mode is Motion.RAMP:
            self._track_read += n
        self.history = np.vstack([self.history, references_mm[-3:]])[-3:]

    # --- straight-line motion from the recent references ----------------------------------

    def _motion(self) -> tuple[Array, Array, float, float]:
        """Position, unit direction, speed and along-path acceleration of the reference."""
        try:
            p = forward_kinematics(self.robot, self.history, cables=(2, 3))
        except ValueError:  # lengths that meet no pose: nothing to continue along
            return np.zeros(2), np.zeros(2), 0.0, 0.0
        v_now = (p[2] - p[1]) / self.ts_s
        v_before = (p[1] - p[0]) / self.ts_s
        speed = float(np.hypot(*v_now))
        if speed <= _AT_REST_MM_S:
            return p[2], np.zeros(2), 0.0, 0.0
        accel = (speed - float(np.hypot(*v_before))) / self.ts_s
        return p[2], v_now / speed, speed, accel

    def _start_extrapolation(self) -> None:
        p0, direction, speed, accel = self._motion()
        decel = max(-accel, 0.0)  # keep slowing if it was, never speed up
        t = np.arange(1, self.timeout_cycles + 1) * self.ts_s
        if decel > 0:
            t_stop = speed / decel
            s = np.where(t < t_stop, speed * t - 0.5 * decel * t**2, speed**2 / (2 * decel))
        else:
            s = speed * t
        self._set_track(p0, direction, s, Motion.EXTRAPOLATE)
        self._starved = self._missed = 0

    def _set_track(self, p0: Array, direction: Array, s_mm: Array, mode: Motion) -> None:
        points = p0[None, :] + s_mm[:, None] * direction[None, :]
        self._track = cable_lengths_mm(self.robot, points)[:, 1:3]
        self._track_read = 0
        self.mode = mode
