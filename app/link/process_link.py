"""The drive link process, from the web process's side: ``ProcessLink`` and ``LinkedDrive``.

``ProcessLink`` starts the link process (app/link/serve.py), supervises it and speaks the
messages of app/link/messages.py over one pipe. A thread of its own reads the pipe: chunks
go to the dispatcher's queue, replies to the one caller waiting, and every message's
telemetry becomes the drive's latest, which ``LinkedDrive.telemetry()`` returns without
asking the link (the scene and the telemetry sockets read it 25 times a second).

Supervision: when the process dies (or does not answer a request within
``reply_timeout_s``, and is then killed), the request in flight and ``next_chunk`` raise
``DriveLinkLostError`` in words; the dispatcher ends the active run as interrupted and
calls ``restart``, which starts a new process with a new drive. The web process holds a
lock only to send one request at a time: nothing the link's tick needs.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import multiprocessing
import queue
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any

from app.drive.backend import DriveBackend
from app.drive.errors import DriveLinkLostError, DriveStateError
from app.drive.faults import FaultKind
from app.drive.protocol import Array, Drive, DriveEvent, DriveTelemetry, DriveTrace
from app.drive.state_machine import DriveState
from app.link.messages import (
    Chunk,
    DriveCommand,
    Failed,
    Ready,
    Reply,
    Request,
    Setpoints,
    StreamOpened,
)
from app.link.protocol import LinkInfo
from app.link.serve import serve_link

log = logging.getLogger("cdpr.link")
C = DriveCommand
_LOST = object()  # put in both queues when the process has died


class ProcessLink:
    def __init__(
        self,
        make_drive: Callable[[], Drive],
        tick_s: float,
        lookahead_s: float,
        *,
        paced: bool,
        start_timeout_s: float = 60.0,
        reply_timeout_s: float = 10.0,
    ) -> None:
        self.paces = paced
        self._make_drive = make_drive
        self._tick_s = tick_s
        self._lookahead_s = lookahead_s
        self._start_timeout_s = start_timeout_s
        self.reply_timeout_s = reply_timeout_s
        self._numbers = itertools.count(1)
        self._requests = threading.Lock()  # one request in flight at a time
        self._closing = False
        self.starts = 0  # how many link processes were started (1 + the restarts)
        self._drive = LinkedDrive(self)
        self._start()

    # --- the process -----------------------------------------------------------------

    def _start(self) -> None:
        context = multiprocessing.get_context("spawn")  # the console runs threads: no fork
        ours, theirs = context.Pipe()
        process = context.Process(
            target=serve_link,
            args=(theirs, self._make_drive, self._tick_s, self._lookahead_s, self.paces),
            name="cdpr-drive-link",
            daemon=True,
        )
        process.start()
        theirs.close()  # only the link holds that end: its death is our end-of-file
        first = self._first_message(ours, process)
        if isinstance(first, Failed):
            process.join(5.0)
            ours.close()
            raise first.error
        self.process, self._conn = process, ours
        self.telemetry: DriveTelemetry = first.telemetry
        self.has_fault_injector = first.has_fault_injector
        self.last_backend = first.backend
        self.lost: str | None = None
        self._replies: queue.Queue[object] = queue.Queue()
        self._chunks: queue.Queue[object] = queue.Queue()
        self.starts += 1
        threading.Thread(
            target=self._receive,
            args=(ours, process, self._replies, self._chunks),
            name="cdpr-link-receiver",
            daemon=True,
        ).start()

    def _first_message(self, conn: Connection, process: BaseProcess) -> Ready | Failed:
        if conn.poll(self._start_timeout_s):
            with contextlib.suppress(EOFError, OSError):
                message: Ready | Failed = conn.recv()
                return message
        alive = process.is_alive()
        process.kill()
        process.join(5.0)
        conn.close()
        raise DriveLinkLostError(
            f"the drive link process did not start within {self._start_timeout_s:g} s"
            if alive
            else f"the drive link process ended as it started (exit code {process.exitcode})"
        )

    def _receive(
        self,
        conn: Connection,
        process: BaseProcess,
        replies: queue.Queue[object],
        chunks: queue.Queue[object],
    ) -> None:
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):
                break
            if isinstance(message, Chunk):
                self.telemetry = message.trace.telemetry
                if message.backend is not None:
                    self.last_backend = message.backend
                chunks.put(message)
            else:
                if isinstance(message, Reply):
                    self.telemetry = message.telemetry
                replies.put(message)
        process.join(2.0)
        if not self._closing:
            self.lost = (
                f"the drive link process stopped (exit code {process.exitcode}); "
                "the console starts a new one"
            )
            log.error("%s", self.lost)
        replies.put(_LOST)
        chunks.put(_LOST)

    def restart(self) -> None:
        """A new link process in place of a dead one (its drive starts afresh: disabled)."""
        with self._requests:
            if self.lost is None:
                return
            self._reap()
            self._start()
        log.warning("drive link restarted (start %d)", self.starts)

    def _reap(self) -> None:
        process, conn = self.process, self._conn
        if process.is_alive():
            process.kill()
        process.join(5.0)
        conn.close()

    def close(self) -> None:
        """STOP the link (its drive leaves the bus), then make sure the process has ended."""
        self._closing = True  # the end-of-file that follows is no death
        with contextlib.suppress(DriveLinkLostError):
            self._ask(C.STOP)
        self.process.join(5.0)
        self._reap()

    # --- requests --------------------------------------------------------------------

    def _ask(self, command: DriveCommand, *args: Any) -> Reply:
        with self._requests:
            if self.lost is not None:
                raise DriveLinkLostError(self.lost)
            number = next(self._numbers)
            try:
                self._conn.send(Request(number, command, args))
            except (OSError, EOFError, BrokenPipeError) as exc:
                raise DriveLinkLostError(f"the drive link process is gone ({exc})") from exc
            while True:
                try:
                    message = self._replies.get(timeout=self.reply_timeout_s)
                except queue.Empty:
                    self.process.kill()  # hung: the receiver sees it die, and says lost
                    raise DriveLinkLostError(
                        f"the drive link process did not answer {command} within "
                        f"{self.reply_timeout_s:g} s: it was stopped, and a new one starts"
                    ) from None
                if message is _LOST:
                    raise DriveLinkLostError(self.lost or "the drive link process stopped")
                if isinstance(message, Failed) and message.number == number:
                    raise message.error
                if isinstance(message, Reply) and message.number == number:
                    return message

    def call(self, command: DriveCommand, *args: Any) -> Any:
        return self._ask(command, *args).value

    # --- the Link protocol (app/link/protocol.py) ------------------------------------

    def info(self) -> LinkInfo:
        return LinkInfo(
            runs_in="process",
            paced=self.paces,
            pid=self.process.pid,
            starts=self.starts,
            lost=self.lost,
        )

    @property
    def drive(self) -> LinkedDrive:
        return self._drive

    def open_stream(self, setpoints_mm: Setpoints) -> StreamOpened:
        opened: StreamOpened = self.call(C.OPEN_STREAM, setpoints_mm)
        return opened

    def close_stream(self) -> None:
        self.call(C.CLOSE_STREAM)

    def take_events(self) -> tuple[list[DriveEvent], int]:
        reply = self._ask(C.TAKE_EVENTS)
        return reply.value, reply.next_chunk

    def next_chunk(self, lag_s: float = 0.0) -> Chunk | None:
        if not self.paces:
            chunk: Chunk = self.call(C.STEP)
            return chunk
        try:
            message = self._chunks.get(timeout=1.0)
        except queue.Empty:
            return None
        if message is _LOST:
            raise DriveLinkLostError(self.lost or "the drive link process stopped")
        assert isinstance(message, Chunk)
        return message


class LinkedFaultInjector:
    """Fault injection into the simulator behind the link (app/drive/faults.py)."""

    def __init__(self, link: ProcessLink) -> None:
        self._link = link

    def inject_fault(self, kind: FaultKind, after_s: float = 0.0) -> None:
        self._link.call(C.INJECT_FAULT, kind, after_s)

    def clear_fault(self, kind: FaultKind | None = None) -> None:
        self._link.call(C.CLEAR_FAULT, kind)


class LinkedDrive:
    """The ``Drive`` protocol across the link: commands are requests, telemetry is the
    latest the link sent. The setpoint stream and ``sync`` are the link's own."""

    def __init__(self, link: ProcessLink) -> None:
        self._link = link
        self._injector = LinkedFaultInjector(link)

    @property
    def state(self) -> DriveState:
        return self._link.telemetry.state

    def telemetry(self) -> DriveTelemetry:
        return self._link.telemetry

    def backend(self) -> DriveBackend:
        """The drive's own account, as the link last sent it: at its start, then in every
        chunk after a change (a CANopen node's NMT state). Asked of no one: GET /drive
        reads it 50 times a second under load."""
        return self._link.last_backend

    @property
    def fault_injector(self) -> LinkedFaultInjector | None:
        return self._injector if self._link.has_fault_injector else None

    def close(self) -> None:
        self._link.close()

    def enable(self) -> None:
        self._link.call(C.ENABLE)

    def disable(self) -> None:
        self._link.call(C.DISABLE)

    def home(self) -> None:
        self._link.call(C.HOME)

    def fault_reset(self) -> None:
        self._link.call(C.FAULT_RESET)

    def quick_stop(self, reason: str = "") -> None:
        self._link.call(C.QUICK_STOP, reason)

    def halt(self) -> None:
        self._link.call(C.HALT)

    def configure(self, control_rate_hz: float, quick_stop_decel_mm_s2: float) -> None:
        self._link.call(C.CONFIGURE, control_rate_hz, quick_stop_decel_mm_s2)

    def take_events(self) -> list[DriveEvent]:
        events: list[DriveEvent] = self._link.call(C.TAKE_EVENTS)
        return events

    def stream_setpoints(self, setpoints_mm: Array) -> None:
        raise DriveStateError(_STREAMED_BY_THE_LINK)

    def end_stream(self) -> None:
        raise DriveStateError(_STREAMED_BY_THE_LINK)

    def sync(self, cycles: int) -> DriveTrace:
        raise DriveStateError(_STREAMED_BY_THE_LINK)


_STREAMED_BY_THE_LINK = (
    "the drive link process streams the setpoints and runs the cycles itself: "
    "open a stream on the link (ProcessLink.open_stream) instead"
)
