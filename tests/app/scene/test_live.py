"""The live feed reads the dispatcher's snapshot into what the scene shows."""

from __future__ import annotations

import math
from typing import Any

from app.runs.snapshot import Snapshot
from app.scene.live import LiveFeed, LiveState
from app.scene.summary import events_md, live_md, status_html
from tests.app.scene.conftest import snapshot_of, telemetry_of

SNAPSHOT: dict[str, Any] = {
    "drive": {
        "t_s": 12.5,
        "state": "operation_enabled",
        "homed": True,
        "cable_length_mm": (1280.6, 1077.0, 1077.0, 1280.6),
        "tension_n": (30.1, 29.9),
        "x_mm": 1000.0,
        "y_mm": 800.0,
        "drive_position_mm": (1000.1, 800.2),
    },
    "run": {"run_id": "abc", "plan_id": "p1", "mission_name": "wall7", "state": "running",
            "progress": 0.25},
}  # fmt: skip


def test_a_dispatcher_snapshot_becomes_a_live_state() -> None:
    live = LiveState.from_snapshot(snapshot_of(SNAPSHOT))
    assert live.drive_state == "operation_enabled"
    assert live.homed
    assert live.position_mm == (1000.0, 800.0)
    assert live.cable_length_mm == (1280.6, 1077.0, 1077.0, 1280.6)
    assert live.tension_n == (30.1, 29.9)
    assert (live.run_id, live.run_state, live.progress) == ("abc", "running", 0.25)
    assert (live.mission_name, live.plan_id, live.t_s) == ("wall7", "p1", 12.5)
    assert live.run_active
    words = live_md(live)
    assert "25 %" in words and "(1000.0, 800.0) mm" in words
    status = status_html(live)
    assert ">Ready</b>" in status and "operation_enabled" in status  # the CiA name: tooltip
    assert "operation" in words  # ... and small print in the Run tab


def test_without_the_sensors_the_encoders_place_the_platform() -> None:
    drive = {**SNAPSHOT["drive"], "x_mm": None, "y_mm": None}
    live = LiveState.from_snapshot(snapshot_of({**SNAPSHOT, "drive": drive}))
    assert live.position_mm == (1000.1, 800.2)


def test_a_fault_is_told_in_words() -> None:
    snap = snapshot_of({"drive": {"state": "fault", "fault": "L3 lags its setpoint by 12.0 mm"}})
    live = LiveState.from_snapshot(snap)
    assert live.fault == "L3 lags its setpoint by 12.0 mm"
    assert "<b>Fault: L3 lags its setpoint by 12.0 mm</b>" in status_html(live)
    assert "L3 lags" in live_md(live)
    assert not live.run_active


def test_non_finite_figures_are_not_shown() -> None:
    drive = {**SNAPSHOT["drive"], "tension_n": (math.nan, 30.0), "x_mm": math.inf}
    drive["drive_position_mm"] = (math.nan, 800.0)
    live = LiveState.from_snapshot(snapshot_of({"drive": drive}))
    assert live.position_mm is None and live.tension_n is None
    assert live.run_id is None and live.progress is None


def test_the_drive_alone_gives_its_state_without_a_run() -> None:
    live = LiveState.from_snapshot(telemetry_of(SNAPSHOT["drive"]))
    assert (live.drive_state, live.position_mm, live.run_id) == (
        "operation_enabled",
        (1000.0, 800.0),
        None,
    )


def test_the_feed_survives_a_failing_read() -> None:
    seen: list[LiveState] = []
    calls = iter([RuntimeError("bus down"), snapshot_of(SNAPSHOT)])

    def read() -> Snapshot:
        value = next(calls)
        if isinstance(value, Exception):
            raise value
        return value

    feed = LiveFeed(read, seen.append)
    assert feed.poll_once() is None
    assert feed.poll_once() is not None
    assert seen[0].run_id == "abc"


def test_events_are_listed_newest_last() -> None:
    events = [{"t_s": float(i), "kind": "state", "message": f"m{i}"} for i in range(40)]
    text = events_md("abc", events)
    assert "last 30 of 40" in text
    assert "m39" in text and "m5" not in text
    assert "No run yet" in events_md(None, [])
