"""One tick of the drive link: stream what the drive needs next, let its cycles pass, and
say what came back (``Cycle.step`` -> ``Chunk``).

The cycle owns the drive and the open setpoint stream: a run's whole program, handed over
at its start (or at a resume) as one array, fed ``tick_s + lookahead_s`` ahead of the drive
as a fieldbus master would. It knows nothing of runs, records or HTTP: that is the
dispatcher's, in the web process. The same class runs in the link process
(app/link/serve.py) and in the web process's own thread (app/link/local.py).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from app.drive.errors import DriveError
from app.drive.protocol import Drive
from app.drive.state_machine import DriveState
from app.link.messages import Chunk, DriveCommand, Setpoints, StreamOpened
from app.link.wall_clock import WallClockStarvation


class _Stream:
    def __init__(self, stream_id: int, setpoints_mm: Setpoints) -> None:
        self.stream_id = stream_id
        self.setpoints_mm = setpoints_mm
        self.sent = 0
        self.ended = False  # end_stream was sent: all of it is in the drive


class Cycle:
    def __init__(
        self,
        drive: Drive,
        tick_s: float,
        lookahead_s: float,
        *,
        wall_clock: Callable[[], float],
        count_starvation: bool,
    ) -> None:
        self.drive = drive
        self.tick_s = tick_s
        self.lookahead_s = lookahead_s
        self._wall_clock = wall_clock
        self._count_starvation = count_starvation  # only a realtime clock can starve
        self._starvation = WallClockStarvation()
        self._stream: _Stream | None = None
        self._streams_opened = 0
        self.next_chunk = 0  # the number of the chunk the next step makes
        self._backend = drive.backend()  # the last one a chunk carried
        # Feeding and opening or closing the stream exclude each other: once close_stream
        # returns, nothing more of the stream reaches the drive (a pause halts after it).
        self._lock = threading.Lock()

    def open_stream(self, setpoints_mm: Setpoints) -> StreamOpened:
        """Stream these setpoints from the next step on, in place of any open stream."""
        with self._lock:
            self._streams_opened += 1
            stream = _Stream(self._streams_opened, np.asarray(setpoints_mm, dtype=np.float64))
            self._stream = stream
            self._starvation.forget()  # the wait before a stream opens starves nothing
            telemetry = self.drive.telemetry()
            return StreamOpened(
                stream.stream_id, telemetry.setpoints_received, telemetry.t_s, self.next_chunk
            )

    def close_stream(self) -> None:
        """Stream nothing more; the dispatcher closes before it halts or stops the drive."""
        with self._lock:
            self._stream = None
            self._starvation.forget()

    def command(self, command: DriveCommand, args: tuple[Any, ...]) -> Any:
        """A drive command (or fault injection) in the cycle's thread, between two steps."""
        if command is DriveCommand.OPEN_STREAM:
            return self.open_stream(args[0])
        if command is DriveCommand.CLOSE_STREAM:
            return self.close_stream()
        if command is DriveCommand.STOP:
            return None  # the link process ends after its answer (app/link/serve.py)
        if command in (DriveCommand.INJECT_FAULT, DriveCommand.CLEAR_FAULT):
            injector = self.drive.fault_injector
            if injector is None:
                return None  # Ready said so: the web side refuses in words, never asks
            return getattr(injector, str(command))(*args)
        return getattr(self.drive, str(command))(*args)

    def step(self, lag_s: float = 0.0) -> Chunk:
        now_s = self._wall_clock()
        with self._lock:
            self._feed()
            if self._count_starvation:
                self._starvation.fed(now_s, self._open_stream_s())
            stream = self._stream
            # Numbered before the sync: a dispatch during it (another thread, a local link)
            # learns the next number, so this chunk is not the new run's.
            number, self.next_chunk = self.next_chunk, self.next_chunk + 1
        cycles = max(1, round(self.tick_s * self.drive.telemetry().control_rate_hz))
        trace = self.drive.sync(cycles)
        backend = self.drive.backend()
        changed, self._backend = backend != self._backend, backend
        chunk = Chunk(
            number=number,
            trace=trace,
            stream_id=0 if stream is None else stream.stream_id,
            stream_ended=stream is not None and stream.ended,
            lag_s=lag_s,
            underrun_ticks=self._starvation.underrun_ticks,
            starved_s=self._starvation.starved_s,
            backend=backend if changed else None,
        )
        return chunk

    def _feed(self) -> None:
        stream = self._stream
        if stream is None or stream.ended:
            return
        telemetry = self.drive.telemetry()
        if telemetry.state is not DriveState.OPERATION_ENABLED:
            return
        rate = telemetry.control_rate_hz
        want = round((self.tick_s + self.lookahead_s) * rate) - telemetry.buffered_setpoints
        total = stream.setpoints_mm.shape[0]
        try:
            if want > 0 and stream.sent < total:
                block = stream.setpoints_mm[stream.sent : stream.sent + want]
                self.drive.stream_setpoints(block)
                stream.sent += block.shape[0]
            if stream.sent >= total:
                self.drive.end_stream()
                stream.ended = True
        except DriveError:
            pass  # the drive changed state under us: the dispatcher sees it and ends the run

    def _open_stream_s(self) -> float | None:
        """The setpoint time buffered in the drive while a stream feeds it, else None."""
        stream = self._stream
        if stream is None or stream.ended:
            return None
        telemetry = self.drive.telemetry()
        if telemetry.state is not DriveState.OPERATION_ENABLED:
            return None
        return telemetry.buffered_setpoints / telemetry.control_rate_hz
