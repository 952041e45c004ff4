"""Bad input on findings and work orders: clear errors, and nothing stored changes."""

from __future__ import annotations

import time
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.findings.vocabulary import KINDS, NOTE_MAX, SEVERITIES

from .conftest import OPERATOR, TWO_DEFECTS, VIEWER, plan, ready, wait_end

GOOD = {"kind": "crack", "severity": "repair_next_outage", "note": "hairline, 20 mm"}


def _url(run_id: str, waypoint: int = 1) -> str:
    return f"/api/v1/runs/{run_id}/defects/{waypoint}/finding"


@pytest.fixture
def stored(client: TestClient, run: dict[str, Any]) -> tuple[str, str]:
    r = client.put(_url(run["run_id"]), json=GOOD, headers=OPERATOR)
    assert r.status_code == 201
    return run["run_id"], r.headers["ETag"]


def _unchanged(client: TestClient, run_id: str, etag: str) -> None:
    got = client.get(_url(run_id), headers=VIEWER)
    assert got.headers["ETag"] == etag and got.json()["kind"] == "crack"
    assert len(client.get(_url(run_id) + "/history", headers=VIEWER).json()["changes"]) == 1


@pytest.mark.parametrize(
    ("body", "field", "words"),
    [
        ({**GOOD, "kind": "rust"}, "kind", KINDS),
        ({**GOOD, "severity": "bad"}, "severity", SEVERITIES),
        ({**GOOD, "note": "x" * (NOTE_MAX + 1)}, "note", (f"at most {NOTE_MAX} characters",)),
        ({**GOOD, "note": "bell\x07"}, "note", ("U+0007",)),
        ({**GOOD, "measured_size_mm": -2}, "measured_size_mm", ("greater than 0",)),
        ({**GOOD, "colour": "red"}, "colour", ("Extra inputs",)),
    ],
)
def test_a_bad_finding_is_refused_naming_the_field_and_what_is_allowed(
    client: TestClient, stored: tuple[str, str], body: dict[str, Any], field: str,
    words: tuple[str, ...],
) -> None:  # fmt: skip
    run_id, etag = stored
    r = client.put(_url(run_id), json=body, headers={**OPERATOR, "If-Match": etag})
    assert r.status_code == 422
    reasons = {e["field"]: e["reason"] for e in r.json()["errors"]}
    assert field in reasons, reasons
    for word in words:
        assert word in reasons[field]
    _unchanged(client, run_id, etag)


def test_a_viewer_may_not_write_a_finding(client: TestClient, stored: tuple[str, str]) -> None:
    run_id, etag = stored
    r = client.put(_url(run_id), json=GOOD, headers={**VIEWER, "If-Match": etag})
    assert r.status_code == 403 and "operator role" in r.json()["detail"]
    r = client.put(_url(run_id, 2), json=GOOD, headers=VIEWER)
    assert r.status_code == 403
    assert client.get(_url(run_id, 2), headers=VIEWER).status_code == 404
    _unchanged(client, run_id, etag)


def test_stale_or_missing_preconditions_are_refused(
    client: TestClient, stored: tuple[str, str]
) -> None:
    run_id, etag = stored
    r = client.put(_url(run_id), json=GOOD, headers={**OPERATOR, "If-Match": '"0123456789abcdef"'})
    assert r.status_code == 412 and "changed by j.doe" in r.json()["detail"]
    r = client.put(_url(run_id), json=GOOD, headers=OPERATOR)
    assert r.status_code == 428 and "If-Match" in r.json()["detail"]
    r = client.put(_url(run_id), json=GOOD, headers={**OPERATOR, "If-None-Match": "*"})
    assert r.status_code == 412 and "already has a finding" in r.json()["detail"]
    r = client.put(_url(run_id, 2), json=GOOD, headers={**OPERATOR, "If-Match": etag})
    assert r.status_code == 412 and "no finding yet" in r.json()["detail"]
    assert client.get(_url(run_id, 2), headers=VIEWER).status_code == 404
    _unchanged(client, run_id, etag)


def test_a_defect_the_run_never_captured_is_refused_in_words(client: TestClient) -> None:
    ready(client)
    slow = {**TWO_DEFECTS, "waypoints": [{**w, "dwell_s": 30.0} if "dwell_s" in w else w
                                          for w in TWO_DEFECTS["waypoints"]]}  # fmt: skip
    r = client.post("/api/v1/runs", json={"plan_id": plan(client, slow)}, headers=OPERATOR)
    run_id = r.json()["run_id"]
    deadline = time.monotonic() + 30
    while client.get(f"/api/v1/runs/{run_id}/report", headers=VIEWER).json()["defects"][0][
        "status"
    ] != "captured":  # fmt: skip
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert client.post(f"/api/v1/runs/{run_id}/abort", headers=OPERATOR).status_code == 200
    wait_end(client, run_id)
    r = client.put(_url(run_id, 2), json=GOOD, headers=OPERATOR)
    assert r.status_code == 409
    assert (
        "never captured waypoint 2 (tube 7)" in r.json()["detail"]
        and "missed" in r.json()["detail"]
    )
    r = client.put(_url(run_id, 0), json=GOOD, headers=OPERATOR)
    assert r.status_code == 404 and "not a defect" in r.json()["detail"]
    r = client.put(_url("no-such-run", 1), json=GOOD, headers=OPERATOR)
    assert r.status_code == 404
    assert client.put(_url(run_id, 1), json=GOOD, headers=OPERATOR).status_code == 201
    page = client.get("/api/v1/findings", params={"run_id": run_id}, headers=VIEWER).json()
    assert [f["waypoint"] for f in page["findings"]] == [1]


@pytest.mark.parametrize("work_order", ["WO\x1b[31m", "line\nbreak", "x" * 65, " "])
def test_a_work_order_with_control_characters_or_too_long_is_refused(
    client: TestClient, work_order: str
) -> None:
    ready(client)
    plan_id = plan(client)
    r = client.post("/api/v1/runs", json={"plan_id": plan_id, "work_order": work_order},
                    headers=OPERATOR)  # fmt: skip
    assert r.status_code == 422
    assert [e["field"] for e in r.json()["errors"]] == ["work_order"]
    assert client.get("/api/v1/runs", headers=VIEWER).json()["runs"] == []
    mission = {**TWO_DEFECTS, "name": "bad_wo", "work_order": work_order}
    r = client.post("/api/v1/missions", json=mission, headers=OPERATOR)
    assert r.status_code == 422 and "work_order" in r.json()["detail"]
    assert client.get("/api/v1/missions/bad_wo", headers=VIEWER).status_code == 404


@pytest.mark.parametrize(
    ("params", "fields"),
    [
        ({"tube_min": 90, "tube_max": 80}, ["tube_min", "tube_max"]),
        ({"elevation_min_mm": 33000, "elevation_max_mm": 32000},
         ["elevation_min_mm", "elevation_max_mm"]),
        ({"since": "2026-12-18", "until": "2026-12-01"}, ["since", "until"]),
    ],
)  # fmt: skip
def test_an_inverted_filter_range_is_refused_naming_both_ends(
    client: TestClient, params: dict[str, Any], fields: list[str]
) -> None:
    for path in ("/api/v1/findings", "/api/v1/findings.csv"):
        r = client.get(path, params=params, headers=VIEWER)
        assert r.status_code == 422, r.text
        assert [e["field"] for e in r.json()["errors"]] == fields
        assert "inverted" in r.json()["detail"]


def test_an_unknown_kind_in_a_filter_lists_the_allowed_ones(client: TestClient) -> None:
    r = client.get("/api/v1/findings", params={"kind": "rust"}, headers=VIEWER)
    assert r.status_code == 422 and "'weld_defect'" in r.json()["detail"]
