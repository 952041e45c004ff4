"""What crosses between the web process and the drive link process (docs/drive.md, "The
drive link process"): small frozen values, pickled over one pipe each way.

    web -> link   Request(number, command, args)     one at a time, each answered
    link -> web   Reply(number, value, telemetry, next_chunk)   or Failed(number, error)
                  Chunk(...)                         one per tick, unasked (paced) or as
                                                     the reply's value to STEP (lockstep)
                  Ready(telemetry) / Failed(-1, error)   once, when the drive is up or not

Both directions are ordered: a reply and the chunks around it arrive in the order the link
made them, so the web's copy of the drive's telemetry never goes back in time.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.drive.backend import DriveBackend
from app.drive.protocol import DriveTelemetry, DriveTrace


class DriveCommand(StrEnum):
    """What the web process may ask of the link: the ``Drive`` protocol's commands, fault
    injection, and the stream's own (OPEN_STREAM, CLOSE_STREAM, STEP, STOP)."""

    TAKE_EVENTS = "take_events"
    ENABLE = "enable"
    DISABLE = "disable"
    HOME = "home"
    FAULT_RESET = "fault_reset"
    QUICK_STOP = "quick_stop"
    HALT = "halt"
    CONFIGURE = "configure"
    INJECT_FAULT = "inject_fault"
    CLEAR_FAULT = "clear_fault"
    OPEN_STREAM = "open_stream"
    CLOSE_STREAM = "close_stream"
    STEP = "step"  # lockstep only: run one tick now, answer with its Chunk
    STOP = "stop"  # leave the bus and end the process


@dataclass(frozen=True)
class Request:
    number: int
    command: DriveCommand
    args: tuple[Any, ...] = ()


@dataclass(frozen=True)
class Reply:
    number: int
    value: Any
    telemetry: DriveTelemetry  # the drive right after the command
    next_chunk: int  # the number the link's next chunk will carry


@dataclass(frozen=True)
class Failed:
    number: int  # the request's, or -1: the drive could not be built
    error: BaseException


@dataclass(frozen=True)
class Ready:
    telemetry: DriveTelemetry
    backend: DriveBackend
    has_fault_injector: bool  # a simulated drive (or the CANopen twin) takes injections


@dataclass(frozen=True)
class StreamOpened:
    """OPEN_STREAM's answer: the stream's id, the drive's sequence number of its first
    setpoint (``StreamPosition.base``), the drive's time at the opening and the number of
    the first chunk made after it (the first a run that starts here owns)."""

    stream_id: int
    base: int
    t_s: float
    next_chunk: int


@dataclass(frozen=True)
class Chunk:
    """One tick of the link: what the drive measured (``trace``) and how the tick went.

    ``stream_id`` is the open stream's (0: none has been opened) and ``stream_ended`` whether
    its last setpoint has been sent. ``backend``: the drive's account of itself when it
    changed since the last chunk (a CANopen node's NMT state), else None. ``lag_s``: how
    late the tick started behind its wall-clock slot (0 in lockstep). ``underrun_ticks`` /
    ``starved_s``: the link's totals of feeds a wall-clock drive would have waited for
    (app/link/wall_clock.py).
    """

    number: int
    trace: DriveTrace
    stream_id: int
    stream_ended: bool
    lag_s: float
    underrun_ticks: int
    starved_s: float
    backend: DriveBackend | None = None


Setpoints = NDArray[np.float64]  # (n, 2) mm: L2, L3 per cycle
