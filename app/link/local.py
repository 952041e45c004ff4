"""The drive link in the dispatcher's own thread: ``LocalLink``.

The simulated clock's lockstep runs here (a test ticks, the drive computes its cycles at
once), and so does any dispatcher built around a drive object a test hands in.
"""

from __future__ import annotations

from app.drive.protocol import Drive, DriveEvent
from app.link.cycle import Cycle
from app.link.messages import Chunk, Setpoints, StreamOpened
from app.link.protocol import LinkInfo


class LocalLink:
    paces = False

    def __init__(self, cycle: Cycle) -> None:
        self._cycle = cycle

    def info(self) -> LinkInfo:
        return LinkInfo(runs_in="thread", paced=False, pid=None, starts=1, lost=None)

    @property
    def drive(self) -> Drive:
        return self._cycle.drive

    def open_stream(self, setpoints_mm: Setpoints) -> StreamOpened:
        return self._cycle.open_stream(setpoints_mm)

    def close_stream(self) -> None:
        self._cycle.close_stream()

    def take_events(self) -> tuple[list[DriveEvent], int]:
        return self._cycle.drive.take_events(), self._cycle.next_chunk

    def next_chunk(self, lag_s: float = 0.0) -> Chunk:
        return self._cycle.step(lag_s)

    def restart(self) -> None:
        """Nothing to restart: this link dies only with the process."""

    def close(self) -> None:
        self._cycle.drive.close()
