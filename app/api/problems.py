"""The one place where errors become ``application/problem+json`` (RFC 9457) responses.

AppError -> its status; cdpr_core InputError -> 422 with the fields; PlanningError
-> 422 with every violation; request validation -> 422 with the field paths;
anything unexpected -> 500 with no stack trace (and a log line for the operator).
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.errors import AppError
from cdpr_core import CdprError, InputError, KinematicsError, PlanningError

log = logging.getLogger("cdpr.api")
PROBLEM = "application/problem+json"


def problem(status: int, title: str, detail: str, **extra: Any) -> JSONResponse:
    body = {"type": "about:blank", "title": title, "status": status, "detail": detail, **extra}
    return JSONResponse(body, status_code=status, media_type=PROBLEM)


def _field_path(loc: tuple[Any, ...]) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header"):
        parts = parts[1:] if len(parts) > 1 else parts
    return ".".join(parts)


def _validation_errors(errors: list[Any]) -> list[dict[str, str]]:
    out = []
    for err in errors:
        reason = str(err.get("msg", "invalid"))
        if err.get("type") == "finite_number":
            reason = "must be a finite number (NaN and infinity are refused)"
        out.append({"field": _field_path(tuple(err.get("loc", ()))), "reason": reason})
    return out


def install_problem_handlers(app: FastAPI) -> None:
    @app.exception_handler(AppError)
    async def _app_error(_: Request, exc: AppError) -> JSONResponse:
        return problem(exc.status, exc.title, exc.detail, **exc.extra)

    @app.exception_handler(PlanningError)
    async def _planning(_: Request, exc: PlanningError) -> JSONResponse:
        return problem(
            422,
            "Mission is infeasible",
            f"{len(exc.violations)} limit(s) broken; each is listed under 'violations'",
            violations=[v.to_dict() for v in exc.violations],
        )

    @app.exception_handler(InputError)
    async def _input(_: Request, exc: InputError) -> JSONResponse:
        errors = [{"field": p.field, "reason": p.reason} for p in exc.problems]
        return problem(422, "Invalid input", str(exc), errors=errors)

    @app.exception_handler(KinematicsError)
    async def _kinematics(_: Request, exc: KinematicsError) -> JSONResponse:
        return problem(422, "Impossible cable lengths", str(exc))

    @app.exception_handler(CdprError)
    async def _engine(_: Request, exc: CdprError) -> JSONResponse:
        return problem(422, "Rejected by the planner", str(exc))

    @app.exception_handler(RequestValidationError)
    async def _request(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = _validation_errors(list(exc.errors()))
        detail = "; ".join(f"{e['field']}: {e['reason']}" for e in errors[:10])
        return problem(422, "Invalid request", detail or "the request is not valid", errors=errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        titles = {
            400: "Bad request",
            404: "Not found",
            405: "Method not allowed",
            413: "Body too large",
        }
        return problem(exc.status_code, titles.get(exc.status_code, "Error"), str(exc.detail))

    @app.exception_handler(RecursionError)
    async def _deep(_: Request, __: RecursionError) -> JSONResponse:
        return problem(400, "Body nested too deeply", "the JSON body is nested too deeply to read")

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.error("unexpected %s on %s %s", type(exc).__name__, request.method, request.url.path)
        return problem(500, "Internal error", "the console hit an unexpected error; see its log")
