"""The console's error hierarchy (service layer), drawn once here.

    AppError               base: an expected failure with an HTTP status and words
    ├── NotFoundError      404: no such mission, plan, run
    ├── ConflictError      409: the state forbids it (a run is active, version mismatch,
    │                           drive not enabled and homed, invalid transition)
    ├── PreconditionError  412/428: If-Match missing or stale
    ├── ForbiddenError     403: the token's role may not do this
    ├── KeyReusedError     422: an Idempotency-Key sent again with a different request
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
