"""Operation ids and schema names in /openapi.json (app/api/wire/openapi.py): what a
generated client names its functions and classes, so they must be clean and stable."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from app.api.wire.openapi import OPERATION_ID, name_split_schemas

# The README's mission, as an MES integrator's client calls it.
README_SESSION = {
    ("post", "/api/v1/missions"): "create_mission",
    ("get", "/api/v1/missions/{name}"): "get_mission",
    ("put", "/api/v1/missions/{name}"): "replace_mission",
    ("post", "/api/v1/plans"): "plan_mission",
    ("post", "/api/v1/drive/enable"): "enable_drive",
    ("post", "/api/v1/drive/home"): "home_drive",
    ("post", "/api/v1/runs"): "dispatch_run",
    ("get", "/api/v1/runs/{run_id}"): "get_run",
    ("get", "/api/v1/runs/{run_id}/report"): "get_run_report",
    ("post", "/api/v1/estop"): "emergency_stop",
    ("get", "/api/v1/plant"): "get_plant",
}


def _operations(document: dict[str, Any]) -> dict[tuple[str, str], str]:
    return {
        (method, path): operation["operationId"]
        for path, operations in document["paths"].items()
        for method, operation in operations.items()
    }


def test_every_operation_id_is_snake_case_verb_noun_and_unique(client: TestClient) -> None:
    ids = _operations(client.get("/openapi.json").json())
    assert len(ids) > 40
    bad = [i for i in ids.values() if OPERATION_ID.fullmatch(i) is None or "api_v1" in i]
    assert bad == [], bad
    assert len(set(ids.values())) == len(ids), sorted(ids.values())
    assert {key: ids[key] for key in README_SESSION} == README_SESSION


def test_split_schemas_get_class_names_and_every_reference_follows() -> None:
    document = {
        "paths": {"/m": {"get": {"responses": {"200": {"content": {"application/json": {
            "schema": {"$ref": "#/components/schemas/Mission-Output"}}}}}}}},
        "components": {"schemas": {
            "Mission-Output": {"title": "Mission", "properties": {"w": {"items": {
                "$ref": "#/components/schemas/Waypoint-Output"}}}},
            "Waypoint-Output": {"title": "Waypoint"},
            "Mission-Input": {"title": "Mission"},
            "Problem": {"title": "Problem"},
        }},
    }  # fmt: skip
    named = name_split_schemas(document)
    schemas = named["components"]["schemas"]
    assert sorted(schemas) == ["MissionInput", "MissionOutput", "Problem", "WaypointOutput"]
    assert [schemas[k]["title"] for k in ("MissionInput", "MissionOutput")] == [
        "MissionInput",
        "MissionOutput",
    ]
    answer = named["paths"]["/m"]["get"]["responses"]["200"]["content"]["application/json"]
    assert answer["schema"]["$ref"] == "#/components/schemas/MissionOutput"
    assert schemas["MissionOutput"]["properties"]["w"]["items"]["$ref"] == (
        "#/components/schemas/WaypointOutput"
    )
    assert name_split_schemas(named) == named  # idempotent


def test_the_served_schema_has_no_split_names(client: TestClient) -> None:
    document = client.get("/openapi.json").json()
    schemas = document["components"]["schemas"]
    assert not [k for k in schemas if "-" in k]
    assert {"MissionInput", "MissionOutput", "RunReport", "RunEvents", "SceneState"} <= set(schemas)
