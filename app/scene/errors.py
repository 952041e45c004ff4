"""The scene's own errors: an operator's action refused, with the reason in words.

    SceneError (ValueError)  base: told to the operator as a notice; nothing is wrong inside
    ├── DraftError           app/scene/draft.py: an edit of the draft refused
    ├── ClickError           app/scene/units.py: a click that names no point on the wall
    └── PlaybackError        app/scene/playback.py: an unknown speed, a time that is no number

The scene's actions (``app/scene/console.py``) tell these, the service errors
(``app.errors.AppError``) and the engine's (``cdpr_core.CdprError``) to the operator as they
are. Anything else is a fault inside the console: logged with its traceback, and the
operator is told that something went wrong inside, never shown as if it were a refusal.
They stay ValueErrors, so callers that check a value and catch ValueError keep working.
"""

from __future__ import annotations


class SceneError(ValueError):
    """An operator's action the scene refused; the message says why."""


def inside_error_words(exc: BaseException) -> str:
    """What the operator reads when an action failed inside the console (not a refusal):
    that it did, and where to look; the error's own words are for the log."""
    return (
        f"something went wrong inside the console ({type(exc).__name__}): the action did not "
        "finish; the console's log has the details"
    )
