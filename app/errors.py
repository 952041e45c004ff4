"""The console's error hierarchy (service layer), drawn once here.

    AppError               base: an expected failure with an HTTP status and words
    ├── NotFoundError      404: no such mission, plan, run
    ├── ConflictError      409: the state forbids it (a run is active, version mismatch,
    │                           drive not enabled and homed, invalid transition)
    ├── PreconditionError  412/428: If-Match missing or stale
    ├── ForbiddenError     403: the token's role may not do this
    ├── KeyReusedError     422: an Idempotency-Key sent again with a different request
    ├── InvalidFieldError  422: one field the models let through but a rule refuses (a
    │   │                       reserved mission name); the same shape as a refused request
    │   └── MissionNameError    (app/missions/store.py): a name that cannot be a file here
    └── WorkerStoppedError 503: the planning worker process died mid-plan (try again)

Engine errors (cdpr_core.CdprError) map to 422 in the one exception handler.
"""

from __future__ import annotations

from typing import Any


class AppError(Exception):
    status: int = 400
    title: str = "Bad request"
    headers: dict[str, str] | None = None  # sent with the problem (e.g. Retry-After on a 429)

    def __init__(self, detail: str, *, status_override: int | None = None, **extra: Any) -> None:
        super().__init__(detail)
        self.detail = detail
        self.extra = extra
        if status_override is not None:
            self.status = status_override


class NotFoundError(AppError):
    status = 404
    title = "Not found"


class ConflictError(AppError):
    status = 409
    title = "Conflict"


class PreconditionError(AppError):
    status = 412
    title = "Precondition failed"


class ForbiddenError(AppError):
    status = 403
    title = "Forbidden"


class WorkerStoppedError(AppError):
    status = 503
    title = "Service unavailable"


class KeyReusedError(AppError):
    status = 422
    title = "Idempotency-Key reused for a different request"


class InvalidFieldError(AppError):
    """One field's value refused by a rule: answered exactly as a request the models refuse
    (title "Invalid request", detail "field: reason", ``errors`` naming the field), so a
    client reads every 422 about its input the same way, whichever layer found it."""

    status = 422
    title = "Invalid request"

    def __init__(self, reason: str, *, field: str) -> None:
        detail = reason if reason.startswith(field) else f"{field}: {reason}"
        super().__init__(detail, field=field, errors=[{"field": field, "reason": reason}])
        self.reason = reason
        self.field = field

    def at(self, field: str) -> InvalidFieldError:
        """The same refusal of the same value, under the name the request gave it (a
        mission's ``name`` is ``mission_name`` in a plan request)."""
        return type(self)(self.reason, field=field)
