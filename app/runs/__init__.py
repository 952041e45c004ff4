"""Runs: the dispatcher that plays a plan on the drive, and the run record in SQL."""

from app.runs.dispatcher import Dispatcher
from app.runs.models import ACTIVE_STATES, RunInfo, RunState
from app.runs.store import RunStore

__all__ = ["ACTIVE_STATES", "Dispatcher", "RunInfo", "RunState", "RunStore"]
