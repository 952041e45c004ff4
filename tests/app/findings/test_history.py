"""History by place: every filter, paging newest first, the latest finding per place."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient

from .conftest import VIEWER


def _finding(i: int, **over: Any) -> dict[str, Any]:
    at = f"2026-{1 + i % 12:02d}-{1 + i % 28:02d}T10:00:{i % 60:02d}.000+00:00"
    base = {
        "run_id": f"run{i:04d}", "waypoint": 1, "kind": "pitting", "severity": "monitor",
        "note": "", "measured_size_mm": None, "mission_name": "m", "work_order": None,
        "label": "x", "wall": "rear", "tube": 80, "across_mm": 0.0, "elevation_mm": 32000.0,
        "inspected_at": at, "capture_url": None, "created_at": at, "created_by": "t",
        "updated_at": at, "updated_by": "t", "etag": f"{i:016x}",
    }  # fmt: skip
    return {**base, **over}


ROWS = [
    _finding(0, tube=80, elevation_mm=32000.0, kind="crack", severity="repair_now",
             inspected_at="2024-05-01T08:00:00.000+00:00", work_order="WO-1"),
    _finding(1, tube=80, elevation_mm=32010.0, kind="pitting", severity="monitor",
             inspected_at="2025-05-01T08:00:00.000+00:00", work_order="WO-2"),
    _finding(2, tube=81, elevation_mm=32000.0, kind="erosion", severity="acceptable",
             inspected_at="2025-05-02T08:00:00.000+00:00", work_order="WO-2"),
    _finding(3, tube=95, elevation_mm=40000.0, kind="crack", severity="repair_next_outage",
             inspected_at="2025-05-03T08:00:00.000+00:00", work_order="WO-2"),
    _finding(4, wall="left", tube=80, elevation_mm=32000.0, kind="corrosion",
             inspected_at="2026-01-10T08:00:00.000+00:00", work_order="WO-3"),
]  # fmt: skip


@pytest.fixture
def stored(client: TestClient) -> TestClient:
    client.app.state.services.findings.store.insert_many(ROWS)  # type: ignore[attr-defined]
    return client


def _ids(client: TestClient, **params: Any) -> list[str]:
    r = client.get("/api/v1/findings", params=params, headers=VIEWER)
    assert r.status_code == 200, r.text
    return [f["run_id"] for f in r.json()["findings"]]


@pytest.mark.parametrize(
    ("params", "expected"),
    [
        ({}, ["run0004", "run0003", "run0002", "run0001", "run0000"]),  # newest first
        ({"wall": "rear"}, ["run0003", "run0002", "run0001", "run0000"]),
        ({"wall": "rear", "tube_min": 80, "tube_max": 81}, ["run0002", "run0001", "run0000"]),
        ({"tube_min": 90}, ["run0003"]),
        ({"elevation_min_mm": 32005, "elevation_max_mm": 35000}, ["run0001"]),
        ({"kind": "crack"}, ["run0003", "run0000"]),
        ({"kind": ["crack", "erosion"]}, ["run0003", "run0002", "run0000"]),
        ({"severity": "repair_now"}, ["run0000"]),
        ({"since": "2025-05-02", "until": "2025-05-03"}, ["run0003", "run0002"]),
        ({"until": "2024-12-31"}, ["run0000"]),
        ({"work_order": "WO-2"}, ["run0003", "run0002", "run0001"]),
        ({"work_order": "WO-2", "kind": "crack", "wall": "rear"}, ["run0003"]),
        # the latest at each place: tube 80 at EL 32.0 m was seen in 2024 and again in 2025
        ({"wall": "rear", "latest_per_place": True}, ["run0003", "run0002", "run0001"]),
        ({"latest_per_place": True, "until": "2024-12-31"}, ["run0000"]),
        ({"latest_per_place": True, "severity": "repair_now"}, []),  # no longer the latest
    ],
)
def test_each_filter_selects_what_it_says(
    stored: TestClient, params: dict[str, Any], expected: list[str]
) -> None:
    assert _ids(stored, **params) == expected


def test_pages_follow_each_other_newest_first(stored: TestClient) -> None:
    seen: list[str] = []
    offset: int | None = 0
    while offset is not None:
        page = stored.get("/api/v1/findings", params={"limit": 2, "offset": offset},
                          headers=VIEWER).json()  # fmt: skip
        assert len(page["findings"]) <= 2
        seen += [f["run_id"] for f in page["findings"]]
        offset = page["next_offset"]
    assert seen == _ids(stored)
    assert stored.get("/api/v1/findings", params={"limit": 501}, headers=VIEWER).status_code == 422
