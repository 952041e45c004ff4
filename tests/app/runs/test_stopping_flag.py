"""Between a run's end and the drive's release, the run says it is still stopping, a new
dispatch says when to try again, and the run's events say when the drive is free."""

from __future__ import annotations

import pytest

from app.drive import DriveState
from app.errors import ConflictError
from app.runs import Dispatcher, RunState
from cdpr_core import Plan

from .conftest import tick_until


def test_a_faulted_run_says_it_is_stopping_until_the_drive_is_free(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    dispatcher.tick()
    assert dispatcher.get_run(run.run_id).stopping is False  # running is not stopping
    dispatcher.drive.inject_fault("slack_cable", after_s=dispatcher.drive.telemetry().t_s + 2.0)
    tick_until(dispatcher, lambda: dispatcher.get_run(run.run_id).state is RunState.FAULTED)
    ended = dispatcher.get_run(run.run_id)
    assert ended.stopping is True and ended.to_dict()["stopping"] is True
    with pytest.raises(ConflictError, match="still coming to rest .* stopping: true"):
        dispatcher.dispatch(dwell_plan)
    tick_until(dispatcher, lambda: dispatcher.current_run() is None)
    assert dispatcher.get_run(run.run_id).stopping is False
    messages = [e["message"] for e in dispatcher.events(run.run_id)]
    assert messages[-1] == "at rest: the drive is free for the next run"


def test_a_completed_run_is_never_stopping_once_it_has_let_go(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    run = dispatcher.dispatch(dwell_plan)
    tick_until(dispatcher, lambda: dispatcher.current_run() is None)
    done = dispatcher.get_run(run.run_id)
    assert done.state is RunState.COMPLETED and done.stopping is False


def test_a_reset_during_the_fault_reaction_says_to_wait_for_rest(
    dispatcher: Dispatcher, dwell_plan: Plan
) -> None:
    dispatcher.dispatch(dwell_plan)
    dispatcher.tick()
    dispatcher.drive.inject_fault("slack_cable", after_s=dispatcher.drive.telemetry().t_s + 2.0)
    tick_until(
        dispatcher,
        lambda: dispatcher.drive.telemetry().state is DriveState.FAULT_REACTION_ACTIVE,
    )
    with pytest.raises(ConflictError, match="still braking in its fault reaction"):
        dispatcher.fault_reset()
