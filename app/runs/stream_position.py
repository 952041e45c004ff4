"""Where a run's setpoint stream stands: ``StreamPosition``.

Three index spaces meet here, and only here:

    drive sequence   the drive's count of setpoints received (``DriveTrace.sequence``,
                     ``DriveTelemetry.setpoints_received``), since the drive started
    stream offset    sequence - ``base``: the index into the current ``Program``, whose
                     first setpoint the drive numbered ``base``
    program          (piece, sample of that piece's plan): ``Program.locate(offsets)``

(The mission's own sample numbers, the fourth space, come out of ``Program.locate`` for the
mission piece; the recording keeps them: app/runs/recording.py.)

A pause ends a program early; resuming starts another one (the rest, maybe after a rejoin
leg) at a new ``base``. The link (app/link/) streams the program's setpoints; this is the
dispatcher's account of where that stream stands, from the chunks the link sends back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.runs.program import Program


@dataclass
class StreamPosition:
    program: Program
    base: int = 0  # the drive's sequence number of the program's first setpoint
    last_offset: int | None = None  # stream offset of the last setpoint the drive ran
    ended: bool = False  # the link sent end_stream: the whole program is in the drive
    fed_at_s: float = 0.0  # drive time at which the drive last ran one of its setpoints
    settling_since_s: float | None = None  # drive time the last setpoint was first held
    stream_id: int = 0  # the link's id of the stream that carries ``program`` (0: none yet)

    def restart(self, program: Program, base: int, t_s: float, stream_id: int = 0) -> None:
        """Stream ``program`` from its start; the drive numbers its first setpoint ``base``."""
        self.program, self.base, self.last_offset = program, base, None
        self.stream_id = stream_id
        self.ended = False
        self.fed_at_s = t_s
        self.settling_since_s = None

    @property
    def at_end(self) -> bool:
        """The drive has run the program's last setpoint (and all of it was sent)."""
        return self.ended and self.last_offset == self.program.total - 1

    def offsets(self, sequence: NDArray[np.int64]) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
        """For a trace's sequence numbers: which cycles ran one of this program's setpoints,
        and each cycle's stream offset (meaningful only where the first is True)."""
        offsets = sequence - self.base
        mine = (sequence >= 0) & (offsets >= 0) & (offsets < self.program.total)
        return mine, offsets

    def ran(self, offset: int, t_s: float) -> None:
        """The drive ran the setpoint at stream ``offset`` at drive time ``t_s``."""
        self.last_offset = offset
        self.fed_at_s = t_s
