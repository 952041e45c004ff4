"""The drive link process: the drive and its cycle, away from the web server's interpreter.

``serve_link`` is the process's whole life (started by ``ProcessLink``, app/link/process_link.py):
build the drive, say Ready (or Failed: a bad drive setting, in words), then tick.

- **Paced** (realtime clock): a tick every ``tick_s`` on the wall clock; requests are
  answered between ticks, as they come. Each tick's chunk goes to the web process through
  an outbox, a queue its own thread empties into the pipe: a web process that reads late
  (a long request, a collection) makes the queue grow, never the tick wait.
- **Lockstep** (simulated clock): a tick only when asked (STEP), answered with its chunk.

If the console goes away without a STOP (killed), the pipe's end-of-file says so: the link
stops the drive (quick stop) and ends. ``start_worker`` also ends it once its parent is gone.
"""

from __future__ import annotations

import collections
import contextlib
import gc
import pickle
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import Connection

from app.drive.errors import DriveError
from app.drive.protocol import Drive
from app.link.cycle import Cycle
from app.link.messages import Chunk, DriveCommand, Failed, Ready, Reply, Request
from app.plans.workers import start_worker

_REST_WAIT_S = 3.0  # after the console is gone: how long the quick stop may take to rest
CONSOLE_GONE = "the console stopped answering the drive link: quick stop"


class _Outbox:
    """Messages to the web process, sent by a thread of their own, in order."""

    def __init__(self, conn: Connection) -> None:
        self._conn = conn
        self._queue: collections.deque[object] = collections.deque()
        self._ready = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._send_all, name="cdpr-link-outbox")
        self._thread.start()

    def put(self, message: object) -> None:
        with self._ready:
            self._queue.append(message)
            self._ready.notify()

    def close(self) -> None:
        """Send what is queued, then stop."""
        with self._ready:
            self._closed = True
            self._ready.notify()
        self._thread.join(5.0)

    def _send_all(self) -> None:
        while True:
            with self._ready:
                while not self._queue and not self._closed:
                    self._ready.wait()
                if not self._queue:
                    return
                message = self._queue.popleft()
            try:
                self._conn.send(message)
            except (OSError, EOFError, BrokenPipeError):
                return  # the console is gone: the tick loop learns it from the pipe


def _picklable(exc: BaseException) -> BaseException:
    try:
        pickle.dumps(exc)
    except Exception:  # noqa: BLE001  (any error that does not pickle is sent in words)
        return RuntimeError(f"{type(exc).__name__}: {exc}")
    return exc


def serve_link(
    conn: Connection,
    make_drive: Callable[[], Drive],
    tick_s: float,
    lookahead_s: float,
    paced: bool,
) -> None:
    start_worker()
    try:
        drive = make_drive()
    except Exception as exc:  # noqa: BLE001  (a bad setting: the console refuses to start)
        conn.send(Failed(-1, _picklable(exc)))
        return
    cycle = Cycle(drive, tick_s, lookahead_s, wall_clock=time.monotonic, count_starvation=paced)
    outbox = _Outbox(conn)
    outbox.put(Ready(drive.telemetry(), drive.backend(), drive.fault_injector is not None))
    gc.collect()
    gc.freeze()  # what start-up made is never collected: a full collection stays short
    try:
        (_paced if paced else _lockstep)(conn, cycle, outbox)
    finally:
        with contextlib.suppress(Exception):
            drive.close()
        outbox.close()


def _answer(request: Request, cycle: Cycle, outbox: _Outbox) -> None:
    try:
        if request.command is DriveCommand.STEP:
            value: object = cycle.step()
        else:
            value = cycle.command(request.command, request.args)
    except Exception as exc:  # noqa: BLE001  (raised again in the web process, as it is)
        outbox.put(Failed(request.number, _picklable(exc)))
        return
    outbox.put(Reply(request.number, value, cycle.drive.telemetry(), cycle.next_chunk))


def _handle(conn: Connection, cycle: Cycle, outbox: _Outbox) -> bool:
    """One request: False when the link is to end (STOP, or the console is gone)."""
    try:
        request: Request = conn.recv()
    except (EOFError, OSError):
        _stop_drive(cycle)
        return False
    _answer(request, cycle, outbox)
    return request.command is not DriveCommand.STOP


def _lockstep(conn: Connection, cycle: Cycle, outbox: _Outbox) -> None:
    while _handle(conn, cycle, outbox):
        pass


def _paced(conn: Connection, cycle: Cycle, outbox: _Outbox) -> None:
    next_at = time.monotonic()
    while True:
        next_at += cycle.tick_s
        while (left_s := next_at - time.monotonic()) > 0:
            if conn.poll(left_s) and not _handle(conn, cycle, outbox):
                return
        now = time.monotonic()
        lag_s = now - next_at  # how late this tick starts behind its slot
        if lag_s > 1.0:  # fell far behind (a suspended process): do not burst to catch up
            next_at = now
        outbox.put(cycle.step(lag_s))


def _stop_drive(cycle: Cycle) -> None:
    """The console is gone with a run maybe streaming: stop along the path, come to rest."""
    cycle.close_stream()
    with contextlib.suppress(DriveError):
        cycle.drive.quick_stop(CONSOLE_GONE)
    deadline = time.monotonic() + _REST_WAIT_S
    while time.monotonic() < deadline and not cycle.drive.telemetry().at_rest:
        cycle.step()


__all__ = ["Chunk", "serve_link"]
