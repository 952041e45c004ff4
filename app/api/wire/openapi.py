"""How operations and schemas are named in ``/openapi.json``: one rule each, here.

Operation ids are snake-case verb_noun (``create_mission``, ``plan_mission``,
``get_run_report``): the handler's name, or its entry in ``RENAMED`` where the handler's
name is not a verb and a noun. They are what a generated client calls its functions, so
they must not change when a route's path does (FastAPI's default,
``create_mission_api_v1_missions_post``, does).

Schemas that pydantic splits into an input and an output form (``Mission-Input``,
``Mission-Output``: a model whose serialized form differs from what it accepts) get names
a generator can turn into classes: ``MissionInput`` and ``MissionOutput`` (with the dash
both came out as the one class ``Mission`` and the generator dropped them).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from fastapi import FastAPI
from fastapi.routing import APIRoute

# Handler name -> operation id, where the handler's own name is not verb_noun.
RENAMED = {
    "health": "get_health",
    "robot": "get_robot",
    "create_plan": "plan_mission",
    "plan_progress": "get_plan_progress",
    "get_samples": "get_plan_samples",
    "create_run": "dispatch_run",
    "continue_stopped_run": "continue_run",
    "run_events": "get_run_events",
    "run_report": "get_run_report",
    "run_report_csv": "get_run_report_csv",
    "run_report_pdf": "get_run_report_pdf",
    "run_telemetry": "get_run_telemetry",
    "capture_image": "get_capture_image",
    "propose_for_defects": "propose_stations",
    "finding_history": "get_finding_history",
    "list_findings_csv": "export_findings_csv",
    "login": "sign_in",
    "logout": "sign_out",
    "session": "get_session",
    "scene_state": "get_scene_state",
}
OPERATION_ID = re.compile(r"[a-z]+(_[a-z0-9]+)+")
SPLIT_SCHEMA = re.compile(r"(?P<name>\w+)-(?P<form>Input|Output)")


def operation_id(route: APIRoute) -> str:
    """The operation id of ``route`` (FastAPI's ``generate_unique_id_function``)."""
    return RENAMED.get(route.name, route.name)


def name_split_schemas(document: dict[str, Any]) -> dict[str, Any]:
    """Rename ``X-Input``/``X-Output`` components to ``XInput``/``XOutput``, with their
    titles and every reference to them. Idempotent."""
    schemas = document.get("components", {}).get("schemas", {})
    renames = {
        key: f"{m['name']}{m['form']}"
        for key in schemas
        if (m := SPLIT_SCHEMA.fullmatch(key)) is not None
    }
    if not renames:
        return document
    for old, new in renames.items():
        schema = schemas.pop(old)
        schema["title"] = new
        schemas[new] = schema
    prefix = "#/components/schemas/"
    refs = {prefix + old: prefix + new for old, new in renames.items()}
    _replace_refs(document, refs)
    return document


def _replace_refs(node: Any, refs: dict[str, str]) -> None:
    if isinstance(node, dict):
        ref = node.get("$ref")
        if isinstance(ref, str) and ref in refs:
            node["$ref"] = refs[ref]
        for value in node.values():
            _replace_refs(value, refs)
    elif isinstance(node, list):
        for value in node:
            _replace_refs(value, refs)


def install_schema_names(app: FastAPI) -> None:
    """Name the split schemas in ``app``'s document, after what is installed already."""
    build_openapi: Callable[[], dict[str, Any]] = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = name_split_schemas(build_openapi())
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
