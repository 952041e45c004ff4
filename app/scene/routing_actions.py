"""The scene's words for issue 15: the "Fastest order" result and progress, and the Run
tab's "Continue: 3 of 5 defects left" offer for the newest stopped run.

Kept out of app/scene/console.py, which calls these from a few lines.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from app.runs.continuation import CONTINUABLE, continuation_offer
from app.runs.models import RunState

PROGRESS_AFTER_S = 1.0  # the issue: progress shows where ordering takes longer than this
PROGRESS_EVERY_S = 0.25  # at most this often in the message line


def progress_teller(n_defects: int, tell: Callable[[str], None]) -> Callable[[float], None]:
    """A progress hook that says "ordering N defects: 45 %" once a second has gone by."""
    began = time.monotonic()
    last = [0.0]

    def heard(fraction: float) -> None:
        now = time.monotonic()
        if now - began < PROGRESS_AFTER_S or now - last[0] < PROGRESS_EVERY_S:
            return
        last[0] = now
        tell(f"ordering {n_defects} defects: {100 * fraction:.0f} %")

    return heard


def fastest_words(route: dict[str, Any]) -> str:
    """The time before and after, in words: '42.10 s -> 30.20 s (11.90 s saved, exact)'."""
    how = route.get("method", "")
    if how == "local search":
        how = f"local search, within {100 * route.get('gap_fraction', 0.0):.1f} % of a bound"
    before, after = route["given_time_s"], route["time_s"]
    if route["time_saved_s"] <= 0:
        return f"the order is already the fastest: {after:.2f} s ({how})"
    return (
        f"{before:.2f} s before, {after:.2f} s after: {route['time_saved_s']:.2f} s saved "
        f"({how}); Undo puts the order back"
    )


def continue_offer(dispatcher: Any) -> tuple[str, str] | None:
    """(run_id, "Continue: 3 of 5 defects left") for the newest run when it can be
    continued, else None."""
    if dispatcher is None:
        return None
    newest = dispatcher.list_runs(1, 0)
    if not newest or RunState(str(newest[0].state)) not in CONTINUABLE:
        return None
    run_id = newest[0].run_id
    offer = continuation_offer(dispatcher, run_id)
    if not offer["possible"]:
        return None
    return run_id, f"Continue: {offer['n_left']} of {offer['n_defects']} defects left"


def compare_words(answer: dict[str, Any]) -> str:
    """GET /plans/{id}/fastest-to-sharp in words: 'trapezoid + zv reaches the last sharp
    picture first: 39.37 s (this plan 40.03 s)', or why the mission was not compared."""
    if not answer.get("compared"):
        return f"not compared: {answer.get('why', '')}"
    if answer.get("kind") is None:
        return "no profile kind and shaping can plan this mission"
    shaping = answer.get("shaping")
    name = answer["kind"] + (f" + {shaping}" if shaping else ", unshaped")
    best, own = answer["time_to_last_sharp_s"], answer.get("this_plan_s")
    mine = "" if own is None else f" (this plan {own:.2f} s)"
    refused = sum(1 for o in answer.get("options", []) if o.get("refused"))
    tail = f"; {refused} combination(s) refused" if refused else ""
    return f"{name} reaches the last sharp picture first: {best:.2f} s{mine}{tail}"
