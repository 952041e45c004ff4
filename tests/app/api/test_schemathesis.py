"""Schemathesis against the app's own OpenAPI schema, with an operator token.

Every operation gets generated requests, valid and invalid (schemathesis's examples,
coverage and fuzzing phases; the fuzzing phase is bounded by EXAMPLES_PER_OPERATION).
Each response must be no 5xx and must match what the schema declares for it (status,
content type, headers, body); schema-valid requests must be accepted and invalid ones
refused; the checks' own probes (the request without its token, an undeclared method)
must get the right answers too.

The schema is the app's own ``openapi()``, built once at import (building it starts
nothing). Each operation then runs against a fresh app from ``create_app`` on temporary
folders with the simulated clock; schemathesis starts its lifespan on the first request
and ends it when the test ends. The WebSocket route (/api/v1/telemetry) is not in the
OpenAPI schema, so nothing is generated for it; test_route_security.py covers it.

bench/fuzz_api.py runs this module with thousands of examples per operation
(``CDPR_FUZZ_EXAMPLES``) and reads the figures it writes (``CDPR_FUZZ_STATS``).
"""

from __future__ import annotations

import json
import os
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from fastapi import FastAPI
from hypothesis import HealthCheck, settings
from starlette.types import Receive, Scope, Send

from app.main import create_app
from app.settings import Settings

from .conftest import ROOT

EXAMPLES_PER_OPERATION = int(os.environ.get("CDPR_FUZZ_EXAMPLES", "25"))
OPERATOR_TOKEN = "op-token"
# A schema-valid request may still meet a state it cannot change: a name already taken
# (409), a stale or missing If-Match (412, 428), a plan or run not held (404).
VALID_BUT_REFUSED = ["2xx", "401", "403", "404", "409", "412", "428", "429"]
# Operations that take a mission: the file formats have cross-field rules (the limits each
# profile kind needs, the robot's geometry) and missions can be infeasible; JSON Schema
# can say neither, so a valid-looking mission may get 422, checked by rule_refusals_only.
TAKE_A_MISSION = ["POST /api/v1/missions", "PUT /api/v1/missions/{name}", "POST /api/v1/plans"]
# Filters with ranges: a lower bound above the upper one is refused (422, "Inverted range").
TAKE_A_RANGE = ["GET /api/v1/findings", "GET /api/v1/findings.csv"]
# Places on the plant's walls: a tube or elevation off the wall, or a frame sticking out of
# it, is refused against the plant file (422, "Invalid input"), which JSON Schema cannot see.
TAKE_A_PLACE = ["POST /api/v1/plant/stations", "PUT /api/v1/plant/station"]
RULED = TAKE_A_MISSION + TAKE_A_RANGE + TAKE_A_PLACE
RULE_TITLES = {
    "Inverted range",
    "Mission is infeasible",
    "Impossible cable lengths",
    "Rejected by the planner",
    "Invalid input",  # cdpr_core InputError: e.g. a plan over the sample budget
}


def console_settings(folder: Path) -> Settings:
    return Settings(
        data_dir=folder / "data",
        missions_dir=folder / "missions",
        api_tokens={OPERATOR_TOKEN: "operator", "view-token": "viewer"},
        clock="simulated",
        enable_scene=False,
        viser_port=0,
    )


class CurrentApp:
    """The ASGI app schemathesis calls: the running test's own, set by its fixture."""

    def __init__(self) -> None:
        self.app: FastAPI | None = None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        assert self.app is not None, "the 'app' fixture sets the app under test"
        await self.app(scope, receive, send)


OPENAPI = create_app(console_settings(Path("unused"))).openapi()
CONFIG = schemathesis.Config.from_dict(
    {
        # The operator token, through the schema's own security scheme: schemathesis then
        # knows when a request goes without it (its negative cases and ignored_auth probes).
        "auth": {"openapi": {"HTTPBearer": {"bearer": OPERATOR_TOKEN}}},
        "checks": {"positive_data_acceptance": {"expected-statuses": VALID_BUT_REFUSED}},
        "operations": [
            {
                "include-name": RULED,
                "checks": {
                    "positive_data_acceptance": {"expected-statuses": [*VALID_BUT_REFUSED, "422"]}
                },
            }
        ],
    }
)
CURRENT = CurrentApp()
schema = schemathesis.openapi.from_dict(OPENAPI, config=CONFIG)
schema.app = CURRENT  # the ASGI transport, for the test's requests and the checks' probes
STATUSES: dict[str, Counter[int]] = {}  # per operation: how often each status came back


@pytest.fixture
def app(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[FastAPI]:
    missions = tmp_path / "missions"
    missions.mkdir()
    for name in ("robot.json", "paper_example.json"):
        (missions / name).write_bytes((ROOT / "missions" / name).read_bytes())
    CURRENT.app = create_app(console_settings(tmp_path))
    yield CURRENT.app
    label = request.node.name.partition("[")[2].rstrip("]")
    seen = STATUSES.get(label, Counter())
    # Not a vacuous run: the token got the requests past authentication to the handlers.
    assert sum(n for status, n in seen.items() if status != 401) > 0, (label, seen)
    stats_path = os.environ.get("CDPR_FUZZ_STATS")
    if stats_path:
        Path(stats_path).write_text(json.dumps({k: dict(v) for k, v in STATUSES.items()}))


def rule_refusals_only(
    ctx: schemathesis.CheckContext, response: schemathesis.Response, case: schemathesis.Case
) -> bool | None:
    """A schema-valid mission refused with 422 is refused by a rule JSON Schema cannot
    state: a model validator (pydantic's 'Value error, ...') or the planner."""
    if case.meta is None or not case.meta.generation.mode.is_positive:
        return None
    if case.operation.label not in RULED:
        return None  # elsewhere positive_data_acceptance allows no 422 at all
    if response.status_code != 422:
        return None
    body = response.json()
    if body["title"] in RULE_TITLES:
        return True
    errors = body.get("errors") or []
    assert errors and all(
        e["reason"].startswith("Value error") or _whole_float_for_an_integer(case.body, e)
        for e in errors
    ), f"{case.operation.label}: a schema-valid request got 422: {body['detail']}"
    return True


def _whole_float_for_an_integer(body: object, error: dict[str, str]) -> bool:
    """JSON Schema's "integer" admits 87.0; the strict file models want 87 written as 87
    (a documented choice: nothing is coerced). That refusal is a rule, not a bug."""
    if error["reason"] != "Input should be a valid integer":
        return False
    value = body
    for part in error["field"].split("."):
        if isinstance(value, list) and part.isdigit() and int(part) < len(value):
            value = value[int(part)]
        elif isinstance(value, dict) and part in value:
            value = value[part]
        else:
            return False
    return isinstance(value, float) and value.is_integer()


@schema.parametrize()
@settings(
    max_examples=EXAMPLES_PER_OPERATION,
    deadline=None,
    # One app per operation, shared by its examples on purpose: state builds up as it would.
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
def test_api_conforms_to_its_schema(case: schemathesis.Case, app: FastAPI) -> None:
    response = case.call_and_validate(additional_checks=[rule_refusals_only])
    STATUSES.setdefault(case.operation.label, Counter())[response.status_code] += 1
