"""A run's state and its public summary."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from enum import StrEnum
from typing import Any


class RunState(StrEnum):
    """queued -> running <-> paused -> completed | aborted | faulted; interrupted when the
    process died while the run was active."""

    QUEUED = "queued"
    RUNNING = "running"
    PAUSED = "paused"
    COMPLETED = "completed"
    ABORTED = "aborted"
    FAULTED = "faulted"
    INTERRUPTED = "interrupted"


ACTIVE_STATES = frozenset({RunState.QUEUED, RunState.RUNNING, RunState.PAUSED})


def utc_now() -> str:
    """The current time as ISO 8601 UTC, millisecond resolution."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


@dataclass(frozen=True)
class RunInfo:
    """One dispatch of a plan: where it stands. Times are ISO 8601 UTC strings."""

    run_id: str
    plan_id: str
    mission_name: str
    state: RunState
    progress: float
    created_at: str
    started_at: str | None
    ended_at: str | None
    reason: str | None
    # Ended, but the platform is still coming to rest under the run's control: the next
    # dispatch and a fault reset wait for it. Never stored: true only while it lasts.
    stopping: bool = False

    @property
    def active(self) -> bool:
        return self.state in ACTIVE_STATES

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["state"] = str(self.state)
        return out
