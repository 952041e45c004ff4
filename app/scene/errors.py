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
