"""Answers about the console itself: planning jobs and who did what."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from app.api.wire.base import WireOut


class PlanJob(WireOut):
    """A fastest-order request being worked on."""

    job_id: int
    mission_name: str
    n_defects: int
    fraction: float = Field(description="Fraction done, 0..1")
    elapsed_s: float


class PlanProgress(WireOut):
    """The fastest orders being sought now."""

    jobs: list[PlanJob]


class Action(WireOut):
    """One recorded write: who did what, to what."""

    action_id: int
    at: str = Field(description="ISO 8601 UTC")
    who: str = Field(description="The signed-in name (never the token)")
    action: str = Field(description="run.dispatch, drive.home, finding.put, ...")
    subject: str
    data: dict[str, Any]


class ActionPage(WireOut):
    """A page of recorded writes, newest first."""

    actions: list[Action]
    limit: int
    offset: int
