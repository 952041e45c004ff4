"""The live state at one instant, as the dispatcher hands it out: ``Snapshot``.

One frozen value for every reader: the telemetry socket (it becomes JSON there, and only
there: ``app/api/drive_models.py``'s ``TelemetryFrame``) and the 3D scene's live feed
(``app/scene/live.py``). Readers take typed fields; nobody looks paths up in a dict. It is
made of plain values (strings, numbers, tuples, enums), so the drive link process can
later send it across a pipe as it is.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from app.drive.protocol import DriveTelemetry
from app.drive.status_words import DriveStatus
from app.runs.models import RunInfo, RunState


@dataclass(frozen=True)
class Cadence:
    """How the dispatcher's loop kept pace during runs, since start (see the dispatcher).

    ``buffer_underrun_cycles``: cycles the drive ran with its setpoint buffer dry;
    ``max_tick_lag_s``: the worst lateness of a realtime tick behind its slot;
    ``wall_clock_underrun_ticks`` / ``wall_clock_starved_s``: feeds later than what the
    previous feed had buffered, and by how much in all (realtime only); ``tick_s`` and
    ``lookahead_s``: the loop's own settings, for comparison.
    """

    run_ticks: int
    buffer_underrun_cycles: int
    max_tick_lag_s: float
    wall_clock_underrun_ticks: int
    wall_clock_starved_s: float
    tick_s: float
    lookahead_s: float

    def to_dict(self) -> dict[str, int | float]:
        return asdict(self)


@dataclass(frozen=True)
class Snapshot:
    """The drive, the run that holds it (None: no run) and the loop's cadence at ``at``."""

    at: str  # ISO 8601 UTC, when it was taken
    drive: DriveTelemetry
    run: RunInfo | None
    cadence: Cadence
    estop_latched_at: str | None  # an emergency stop not yet acknowledged
    status: DriveStatus  # the drive's state in words, with the next step

    @property
    def run_id(self) -> str | None:
        return None if self.run is None else self.run.run_id

    @property
    def run_state(self) -> RunState | None:
        return None if self.run is None else self.run.state

    @property
    def progress(self) -> float | None:
        return None if self.run is None else self.run.progress
