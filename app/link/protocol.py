"""What the dispatcher needs of a drive link: ``Link``.

Two implementations: ``LocalLink`` runs the cycle in the dispatcher's own thread (the
simulated clock's lockstep, and tests that hand in a drive of their own); ``ProcessLink``
runs it in a process of its own (app/link/process_link.py), the console's default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

from app.drive.protocol import Drive, DriveEvent
from app.link.messages import Chunk, Setpoints, StreamOpened


@dataclass(frozen=True)
class LinkInfo:
    """Where the drive's cycle runs, for ``GET /api/v1/drive`` and the logs."""

    runs_in: Literal["process", "thread"]
    paced: bool  # the link keeps the wall-clock slots itself
    pid: int | None  # the link process's (None: the console's own thread)
    starts: int  # link processes started: 1, plus one per restart after a death
    lost: str | None  # why the link is down, while it restarts; None: it is up


class Link(Protocol):
    def info(self) -> LinkInfo:
        """Where the cycle runs and whether it is up."""

    @property
    def drive(self) -> Drive:
        """The drive's commands and its latest telemetry (a stand-in across the process)."""

    @property
    def paces(self) -> bool:
        """True: the link keeps the wall-clock slots itself, and ``next_chunk`` waits for
        the next one; False: ``next_chunk`` runs a tick now (the caller paces, or not)."""

    def open_stream(self, setpoints_mm: Setpoints) -> StreamOpened:
        """Stream these (n, 2) setpoints from the next tick on, fed ahead of the drive."""

    def close_stream(self) -> None:
        """Stream nothing more (the drive's halt, quick stop and disable also do this)."""

    def take_events(self) -> tuple[list[DriveEvent], int]:
        """The drive's events not yet in a chunk, and the number of the next chunk: chunks
        before it hold what the drive did before now."""

    def next_chunk(self, lag_s: float = 0.0) -> Chunk | None:
        """The next tick's chunk (None: a pacing link had none within a second).
        LinkLostError when the link process has died."""

    def restart(self) -> None:
        """After LinkLostError: a new link process, with a new drive."""

    def close(self) -> None:
        """Leave the bus and end the link (the console is stopping)."""
