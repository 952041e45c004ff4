"""An MES integrator's client, generated from the console's own /openapi.json with
openapi-python-client (offline: from the fetched file), runs the README's mission against
a real console under uvicorn: create, plan, enable, home, dispatch with an
Idempotency-Key (and its retry), poll, report.

The client is only as typed as the schema: every request body and every JSON answer must
come out as a class named in the schema's components, never ``Any`` and never a model the
generator had to name after the route (``RunReportApiV1RunsRunIdReportGetResponse...``).
"""

from __future__ import annotations

import importlib
import inspect
import json
import re
import subprocess
import sys
import time
import types
import typing
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.e2e.harness import OPERATOR_TOKEN, Console, running_console

PACKAGE = "cdpr_client"
GENERATOR = Path(sys.executable).parent / "openapi-python-client"
# No post hooks: the generator would run ruff over the client; nothing here needs it.
CONFIG = f"package_name_override: {PACKAGE}\nproject_name_override: cdpr-client\npost_hooks: []\n"
MISSION = {
    "name": "wall_b_row_3",
    "waypoints": [
        {"tube": 72, "elevation_mm": 32400, "dwell_s": 2, "label": "crack"},
        {"tube": 84, "elevation_mm": 32550, "dwell_s": 2, "label": "bulge"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
}


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Console]:
    with running_console(tmp_path_factory.mktemp("console"), scene=False) as running:
        yield running


@pytest.fixture(scope="module")
def schema(console: Console) -> dict[str, Any]:
    with urllib.request.urlopen(console.base_url + "/openapi.json", timeout=30) as response:
        document: dict[str, Any] = json.loads(response.read())
    return document


@pytest.fixture(scope="module")
def client_package(
    schema: dict[str, Any], tmp_path_factory: pytest.TempPathFactory
) -> Iterator[types.ModuleType]:
    folder = tmp_path_factory.mktemp("client")
    (folder / "openapi.json").write_text(json.dumps(schema))
    (folder / "config.yaml").write_text(CONFIG)
    done = subprocess.run(
        [str(GENERATOR), "generate", "--path", "openapi.json", "--config", "config.yaml",
         "--output-path", PACKAGE, "--meta", "none"],
        cwd=folder, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    output = done.stdout + done.stderr
    assert done.returncode == 0, output
    # The generator drops what it cannot read and says so; a PNG answer is the one thing
    # it has no type for (GET /runs/{id}/captures/{waypoint}: the bytes, read as such).
    lost = [
        line
        for line in output.splitlines()
        if line.startswith(("Unable to", "Failure to", "Cannot parse", "Invalid"))
        and "Unsupported content_type image/png" not in line
    ]
    assert lost == [], output
    sys.path.insert(0, str(folder))
    try:
        yield importlib.import_module(PACKAGE)
    finally:
        sys.path.remove(str(folder))
        for name in [n for n in sys.modules if n == PACKAGE or n.startswith(PACKAGE + ".")]:
            del sys.modules[name]


def _operations(schema: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {
        operation["operationId"]: operation
        for operations in schema["paths"].values()
        for operation in operations.values()
    }


def _module_of(package: types.ModuleType, operation: dict[str, Any]) -> types.ModuleType:
    tag = re.sub(r"[^a-z0-9]+", "_", operation["tags"][0].lower())  # the generator's folder
    return importlib.import_module(f"{package.__name__}.api.{tag}.{operation['operationId']}")


def _members(annotation: Any) -> list[Any]:
    """The types a (possibly union) annotation admits, less None and UNSET's type."""
    args = typing.get_args(annotation) if isinstance(annotation, types.UnionType) else ()
    members = list(args) if args else [annotation]
    return [m for m in members if m is not type(None) and getattr(m, "__name__", "") != "Unset"]


def _unnamed(members: list[Any], package: types.ModuleType, named: set[str]) -> list[str]:
    """The members that are not a model class for a named schema component."""
    models = importlib.import_module(f"{package.__name__}.models")
    return [
        repr(m)
        for m in members
        if not inspect.isclass(m)
        or getattr(models, m.__name__, None) is not m
        or m.__name__ not in named
    ]


def _answers_json(operation: dict[str, Any]) -> bool:
    return any(
        "application/json" in (response.get("content") or {})
        for status, response in operation["responses"].items()
        if status.startswith("2")
    )


def test_every_body_and_json_answer_is_a_named_model(
    schema: dict[str, Any], client_package: types.ModuleType
) -> None:
    named = set(schema["components"]["schemas"])
    weak_bodies, weak_answers = {}, {}
    for operation_id, operation in _operations(schema).items():
        module = _module_of(client_package, operation)
        if "requestBody" in operation:
            body = inspect.signature(module._get_kwargs).parameters["body"].annotation
            if unnamed := _unnamed(_members(body), client_package, named):
                weak_bodies[operation_id] = unnamed
        if _answers_json(operation):
            answer = inspect.signature(module._parse_response).return_annotation
            if unnamed := _unnamed(_members(answer), client_package, named):
                weak_answers[operation_id] = unnamed
    assert weak_bodies == {}
    assert weak_answers == {}


def test_the_readme_mission_runs_through_the_generated_client(
    console: Console, client_package: types.ModuleType
) -> None:
    api = importlib.import_module(f"{PACKAGE}.api")
    models = importlib.import_module(f"{PACKAGE}.models")
    missions = importlib.import_module(f"{api.__name__}.missions.create_mission")
    plan_mission = importlib.import_module(f"{api.__name__}.plans.plan_mission")
    enable = importlib.import_module(f"{api.__name__}.drive.enable_drive")
    home = importlib.import_module(f"{api.__name__}.drive.home_drive")
    dispatch = importlib.import_module(f"{api.__name__}.runs.dispatch_run")
    get_run = importlib.import_module(f"{api.__name__}.runs.get_run")
    get_report = importlib.import_module(f"{api.__name__}.runs.get_run_report")
    client = client_package.AuthenticatedClient(
        base_url=console.base_url, token=OPERATOR_TOKEN, timeout=httpx.Timeout(60.0)
    )
    with client:
        stored = missions.sync(client=client, body=models.MissionIn.from_dict(MISSION))
        assert isinstance(stored, models.MissionOut), stored
        assert stored.name == "wall_b_row_3"

        plan = plan_mission.sync(
            client=client, body=models.PlanRequest(mission_name="wall_b_row_3")
        )
        assert isinstance(plan, models.PlanOut), plan
        assert plan.mission_name == "wall_b_row_3" and plan.duration_s > 0

        for step in (enable, home):
            answer = step.sync_detailed(client=client)
            assert answer.status_code == 200, answer.content

        order = models.RunCreate(plan_id=plan.plan_id)
        first = dispatch.sync_detailed(client=client, body=order, idempotency_key="mes-order-17")
        assert first.status_code == 202 and isinstance(first.parsed, models.RunOut), first.content
        run_id = first.parsed.run_id
        retry = dispatch.sync_detailed(client=client, body=order, idempotency_key="mes-order-17")
        assert isinstance(retry.parsed, models.RunOut), retry.content
        assert retry.parsed.run_id == run_id  # the retry is the same run, not a second one
        assert retry.headers["Idempotent-Replayed"] == "true"

        deadline = time.monotonic() + 120
        while True:
            run = get_run.sync(run_id, client=client)
            assert isinstance(run, models.RunOut), run
            if run.state.value not in ("queued", "running"):
                break
            assert time.monotonic() < deadline, f"run {run_id} still {run.state.value}"
            time.sleep(0.5)
        assert run.state.value == "completed", run.reason

        report = get_report.sync(run_id, client=client)
        assert isinstance(report, models.RunReport), report
        assert isinstance(report.run, models.RunOut) and report.run.run_id == run_id
        assert [d.label for d in report.defects] == ["crack", "bulge"]
        for defect in report.defects:
            assert isinstance(defect, models.ReportDefect)
            assert defect.status.value == "captured" and defect.tube in (72, 84)
            assert defect.additional_properties == {}  # the wire model lists every key
        assert report.n_captured == 2
        assert report.additional_properties == {}
