"""Telemetry by pages, and old runs' telemetry decimated while events and captures stay.

A 10-minute run at 50 Hz was one 16 MB answer, and the database grew 0.81 MB per
run-minute without end (docs/storage.md)."""

from __future__ import annotations

import math
import sqlite3
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.errors import AppError
from app.main import create_app
from app.runs import RunInfo, RunState, RunStore
from app.runs.report import build_report
from app.runs.retention import prune_once
from app.runs.store import TELEMETRY_COLUMNS, TELEMETRY_PAGE_MAX, Retention
from app.settings import Settings
from tests.app.api.conftest import VIEWER

RATE_HZ = 50.0
NOW = datetime(2027, 3, 1, 12, 0, tzinfo=UTC)


def iso(moment: datetime) -> str:
    return moment.isoformat(timespec="milliseconds")


def add_run(
    store: RunStore, run_id: str, seconds: float, ended: datetime | None, wobble_mm: float = 0.3
) -> list[list[Any]]:
    """A run with ``seconds`` of 50 Hz telemetry, a capture event, ended at ``ended``."""
    state = RunState.RUNNING if ended is None else RunState.COMPLETED
    info = RunInfo(run_id, "plan-1", "mission", state, 0.0, iso(NOW - timedelta(days=400)),
                   None, None if ended is None else iso(ended), None)  # fmt: skip
    store.create_run(info, {"duration_s": seconds}, '{"name": "m"}', [])
    store.add_event(run_id, "state", "running", {"state": "running"}, t_s=0.0)
    store.add_event(run_id, "capture", "tube 7", {"waypoint": 1, "error_mm": 0.1}, t_s=1.0)
    rows = []
    for i in range(int(seconds * RATE_HZ)):
        t = i / RATE_HZ
        off = wobble_mm * math.sin(i * 0.7) + (2.5 if i == 137 else 0.0)  # one spike
        row = [t, "mission", i, "operation_enabled", 500 + t + off, 900.0, 500 + t, 900.0]
        row += [1000.0 + i] * (len(TELEMETRY_COLUMNS) - len(row))
        rows.append(row)
    for start in range(0, len(rows), 250):
        store.add_telemetry(run_id, rows[start : start + 250], 1.0, None)
    return rows


def all_pages(store: RunStore, run_id: str, limit: int) -> tuple[list[dict[str, Any]], int]:
    rows: list[dict[str, Any]] = []
    cursor, pages = None, 0
    while True:
        page, cursor = store.telemetry_page(run_id, limit, cursor)
        rows += page
        pages += 1
        if cursor is None:
            return rows, pages


def test_pages_give_every_row_once_in_order(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "runs.sqlite3")
    try:
        add_run(store, "before", 5, NOW)  # rows of other runs around this one's
        add_run(store, "r", 61, NOW)
        add_run(store, "after", 5, NOW)
        whole = store.telemetry("r")
        assert len(whole) == 3050
        for limit in (1, 7, 1000, 3050, 3051, TELEMETRY_PAGE_MAX):
            rows, pages = all_pages(store, "r", limit)
            assert rows == whole
            assert pages == max(1, math.ceil(3050 / limit))
        page, cursor = store.telemetry_page("r", 3050)
        assert cursor is None  # exactly one page: no empty page after it
    finally:
        store.close()


def test_a_limit_over_the_maximum_is_refused_in_words_not_clamped(
    tmp_path: Path, settings: Settings
) -> None:
    store = RunStore(tmp_path / "runs.sqlite3")
    add_run(store, "r", 1, NOW)
    with pytest.raises(AppError) as caught:
        store.telemetry_page("r", TELEMETRY_PAGE_MAX + 1)
    assert caught.value.status == 422 and caught.value.extra["field"] == "limit"
    assert "10,000" in caught.value.detail
    with pytest.raises(AppError, match="cursor must be the next_cursor"):
        store.telemetry_page("r", 10, "12; DROP TABLE runs")
    store.close()

    with TestClient(create_app(settings)) as client:
        url = "/api/v1/runs/nope/telemetry"
        over = client.get(url, params={"limit": TELEMETRY_PAGE_MAX + 1}, headers=VIEWER)
        assert over.status_code == 422
        assert over.headers["content-type"].startswith("application/problem+json")
        assert "limit" in over.json()["detail"] and "10000" in over.json()["detail"]
        bad = client.get(url, params={"cursor": "x"}, headers=VIEWER)
        assert bad.status_code in (404, 422)  # no such run is checked first


def test_the_api_pages_a_run_and_says_where_the_next_page_starts(settings: Settings) -> None:
    with TestClient(create_app(settings)) as client:
        store: RunStore = client.app.state.services.runs  # type: ignore[attr-defined]
        add_run(store, "r", 30, NOW)  # 1,500 rows
        url = "/api/v1/runs/r/telemetry"
        first = client.get(url, params={"limit": 1000}, headers=VIEWER).json()
        assert len(first["samples"]) == 1000 and first["next_cursor"]
        second = client.get(
            url, params={"limit": 1000, "cursor": first["next_cursor"]}, headers=VIEWER
        ).json()
        assert len(second["samples"]) == 500 and second["next_cursor"] is None
        assert first["samples"] + second["samples"] == store.telemetry("r")
        default = client.get(url, headers=VIEWER).json()
        assert len(default["samples"]) == 1500 and default["decimated_hz"] is None


def test_pruning_keeps_events_and_a_decimated_copy_and_drops_only_old_full_rate_rows(
    tmp_path: Path,
) -> None:
    store = RunStore(tmp_path / "runs.sqlite3")
    try:
        add_run(store, "old", 120, NOW - timedelta(days=31))
        add_run(store, "recent", 120, NOW - timedelta(days=29))
        events = {run: store.events(run) for run in ("old", "recent")}
        record = store.run_record("old")
        full = store.telemetry("old")
        report_before = build_report(store.get_run("old"), record, events["old"], full)

        done = prune_once(store, full_rate_s=30 * 86_400, rate_hz=1.0, now=NOW)

        assert [(d.run_id, d.rows_before) for d in done] == [("old", 6000)]
        kept = store.telemetry("old")
        assert done[0].rows_after == len(kept)
        assert 120 <= len(kept) <= 2 * 120 + 1  # per second: its first row, the worst one
        assert {row["t_s"] for row in full if row["t_s"] == int(row["t_s"])} <= {
            row["t_s"] for row in kept
        }  # the first row of every second
        assert kept[-1] == full[-1]  # and the last
        assert all(row in full for row in kept)  # copies of real rows, nothing invented
        report_after = build_report(store.get_run("old"), record, events["old"], kept)
        assert report_after["max_path_error_mm"] == report_before["max_path_error_mm"]
        assert report_after == report_before
        assert store.decimated("old") is not None and store.decimated("recent") is None
        assert len(store.telemetry("recent")) == 6000  # inside the full-rate window
        assert {run: store.events(run) for run in ("old", "recent")} == events
        assert store.run_record("old") == record
        assert prune_once(store, 30 * 86_400, 1.0, now=NOW) == []  # once per run
    finally:
        store.close()


def test_no_pruning_while_a_run_is_active(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "runs.sqlite3")
    try:
        add_run(store, "old", 10, NOW - timedelta(days=90))
        add_run(store, "moving", 1, None)  # the realtime loop writes meanwhile
        assert prune_once(store, 86_400, 1.0, now=NOW) == []
        assert len(store.telemetry("old")) == 500
    finally:
        store.close()


def test_the_store_prunes_at_start_when_given_a_retention(tmp_path: Path) -> None:
    path = tmp_path / "runs.sqlite3"
    store = RunStore(path)
    add_run(store, "old", 10, datetime.now(UTC) - timedelta(days=2))
    store.close()
    store = RunStore(path, Retention(full_rate_s=86_400, decimated_hz=1.0, every_s=3600))
    try:
        deadline = datetime.now(UTC) + timedelta(seconds=30)
        while store.decimated("old") is None:  # the pass runs on its own thread
            assert datetime.now(UTC) < deadline, "the start-up pass never ran"
            time.sleep(0.01)
        assert len(store.telemetry("old")) <= 21
    finally:
        store.close()
    with sqlite3.connect(path) as raw:
        assert raw.execute("SELECT COUNT(*) FROM run_events").fetchone()[0] == 2
