"""The one place where errors become ``application/problem+json`` (RFC 9457) responses.

AppError -> its status; app.drive's DriveError -> 409 (app/api/drive_problems.py);
cdpr_core InputError -> 422 with the fields; PlanningError
-> 422 with every violation; request validation -> 422 with the field paths;
anything unexpected -> 500 with no stack trace (and a log line for the operator).

The OpenAPI document says so too (``declare_problems``): every error response is
``application/problem+json`` with the ``Problem`` shape, and the errors the app-wide
machinery sends are declared on every operation they can reach, not route by route.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from app.api.drive_problems import drive_status_of
from app.api.schemas import (
    IDEMPOTENCY_KEY_PATTERN,
    IDEMPOTENCY_KEY_RULE,
    MISSION_NAME_PATTERN,
    MISSION_NAME_RULE,
    Problem,
)
from app.api.security_headers import headers_for
from app.drive.errors import DriveError
from app.errors import AppError
from app.json_safe import json_safe
from cdpr_core import CdprError, InputError, KinematicsError, PlanningError

log = logging.getLogger("cdpr.api")
PROBLEM = "application/problem+json"


PROBLEM_REF = "#/components/schemas/Problem"
PATTERN_RULES = {  # a pattern a value did not match, said in words
    MISSION_NAME_PATTERN: MISSION_NAME_RULE,
    IDEMPOTENCY_KEY_PATTERN: IDEMPOTENCY_KEY_RULE,
}
# Sent by the machinery around the handlers: (status, description, which operations).
SHARED_PROBLEMS = (
    (401, "No token, or not a valid one", "secured"),
    (403, "The token's role may not do this, or the cookie came from another origin", "secured"),
    (429, "Too many wrong tokens from this address: wait Retry-After seconds", "secured"),
    (400, "The body is not JSON, or nested too deeply", "body"),
    (413, "The body is over the size limit", "body"),
    (415, "The body is not sent as application/json", "body"),
    (422, "A parameter or the body is not valid", "input"),
)


def problem(
    status: int,
    title: str,
    detail: str,
    headers: dict[str, str] | None = None,
    **extra: Any,
) -> JSONResponse:
    body = {"type": "about:blank", "title": title, "status": status, "detail": detail, **extra}
    return JSONResponse(json_safe(body), status_code=status, media_type=PROBLEM, headers=headers)


def declare_problems(document: dict[str, Any]) -> dict[str, Any]:
    """Amend an OpenAPI document in place to say what the handlers here send.

    FastAPI declares a ``responses={code: {"model": Problem}}`` entry as
    application/json and adds its own 422 shape; the handlers send
    application/problem+json with the ``Problem`` shape for every error. Shared
    errors (401 and 403 behind a token, 400 and 413 with a body, 422 with any
    input) are added where they can happen. Idempotent.
    """
    components = document.setdefault("components", {}).setdefault("schemas", {})
    components.setdefault("Problem", Problem.model_json_schema(ref_template=PROBLEM_REF))
    for operations in document.get("paths", {}).values():
        for operation in operations.values():
            responses = operation.setdefault("responses", {})
            reaches = {
                "secured": bool(operation.get("security")),
                "body": "requestBody" in operation,
                "input": "requestBody" in operation or bool(operation.get("parameters")),
            }
            for status, description, where in SHARED_PROBLEMS:
                if reaches[where]:
                    responses.setdefault(str(status), {"description": description})
            for status, response in responses.items():
                if status[0] in "45":
                    response["content"] = {PROBLEM: {"schema": {"$ref": PROBLEM_REF}}}
    for unused in ("HTTPValidationError", "ValidationError"):
        components.pop(unused, None)  # FastAPI's 422 shape: never sent, replaced above
    return document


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
        elif (err.get("ctx") or {}).get("pattern") in PATTERN_RULES:
            reason = PATTERN_RULES[err["ctx"]["pattern"]]
        elif err.get("type") == "json_invalid":  # its loc is ("body", character offset)
            where = err.get("loc", ("body", "?"))[-1]
            words = (err.get("ctx") or {}).get("error", "")
            out.append({"field": "body", "reason": f"not JSON at character {where}: {words}"})
            continue
        out.append({"field": _field_path(tuple(err.get("loc", ()))), "reason": reason})
    return out


def _allowed_methods(request: Request) -> str:
    """Every method some route serves on this path (Starlette names only the first route's)."""
    routes = request.app.router.routes
    return ", ".join(
        method
        for method in ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS")
        if any(
            route.matches({**request.scope, "method": method})[0] is Match.FULL for route in routes
        )
    )


def install_problem_handlers(app: FastAPI) -> None:
    build_openapi = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:  # FastAPI builds the document once and keeps it
            return declare_problems(build_openapi())
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]

    @app.exception_handler(AppError)
    async def _app_error(_: Request, exc: AppError) -> JSONResponse:
        return problem(exc.status, exc.title, exc.detail, exc.headers, **exc.extra)

    @app.exception_handler(DriveError)  # the drive's refusals: app/api/drive_problems.py
    async def _drive(_: Request, exc: DriveError) -> JSONResponse:
        status, title = drive_status_of(exc)
        return problem(status, title, exc.detail, None, **exc.fields)

    @app.exception_handler(PlanningError)
    async def _planning(_: Request, exc: PlanningError) -> JSONResponse:
        warnings = [] if exc.plan is None else list(exc.plan.warnings)
        hint = "".join(f"; {w}" for w in warnings)  # e.g. a mission in metres, said up front
        return problem(
            422,
            "Mission is infeasible",
            f"{len(exc.violations)} limit(s) broken; each is listed under 'violations'{hint}",
            violations=[v.to_dict() for v in exc.violations],
            warnings=warnings,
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
    async def _request(request: Request, exc: RequestValidationError) -> JSONResponse:
        if isinstance(exc.body, bytes):  # FastAPI keeps a body not sent as JSON as bytes
            sent = request.headers.get("content-type") or "no Content-Type"
            detail = f"send the body as application/json (this one came as {sent})"
            return problem(415, "Unsupported media type", detail)
        errors = _validation_errors(list(exc.errors()))
        detail = "; ".join(f"{e['field']}: {e['reason']}" for e in errors[:10])
        return problem(422, "Invalid request", detail or "the request is not valid", errors=errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        titles = {
            400: "Bad request",
            404: "Not found",
            405: "Method not allowed",
            413: "Body too large",
        }
        headers = dict(exc.headers or {})
        if exc.status_code == 405:  # RFC 9110: Allow lists every method of the resource
            headers["Allow"] = _allowed_methods(request)
        title, detail = titles.get(exc.status_code, "Error"), str(exc.detail)
        if detail == "There was an error parsing the body":  # FastAPI's words for it
            detail = "the body cannot be read as JSON: not UTF-8, or nested too deeply"
        return problem(exc.status_code, title, detail, headers or None)

    @app.exception_handler(RecursionError)
    async def _deep(_: Request, __: RecursionError) -> JSONResponse:
        return problem(400, "Body nested too deeply", "the JSON body is nested too deeply to read")

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.error("unexpected %s on %s %s", type(exc).__name__, request.method, request.url.path)
        detail = "the console hit an unexpected error; see its log"
        # Sent by ServerErrorMiddleware, outside the app's middleware: its headers are set here.
        return problem(500, "Internal error", detail, headers_for(request.scope))
