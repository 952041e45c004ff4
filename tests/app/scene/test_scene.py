"""The Scene's operator actions, with a real viser server on loopback and a fake dispatcher."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from app.scene.summary import run_label
from app.scene.units import MM_PER_UNIT
from tests.app.scene.conftest import FakeClient


def ray_to(x_mm: float, y_mm: float, eye: tuple[float, float, float] = (1.3, 0.4, 2.5)) -> Any:
    target = np.array([x_mm / MM_PER_UNIT, y_mm / MM_PER_UNIT, 0.0])
    direction = target - np.array(eye)
    return np.array(eye), direction / np.linalg.norm(direction)


def click(scene: Any, client: FakeClient, x_mm: float, y_mm: float) -> None:
    """A click on the wall as viser delivers it: a ray, no hit point."""
    origin, direction = ray_to(x_mm, y_mm)
    event = SimpleNamespace(ray_origin=tuple(origin), ray_direction=tuple(direction), client=client)
    scene.view._on_wall_click(event)


def test_the_scene_listens_on_loopback_only(scene: Any) -> None:
    assert scene.server.get_host() == "127.0.0.1"
    assert scene.port > 0
    assert b"<html" in scene.client_html()[:2000].lower()


def test_a_click_on_the_wall_adds_a_waypoint_at_that_point(scene: Any, client: FakeClient) -> None:
    click(scene, client, 1234.5, 876.5)
    waypoint = scene.state()["draft"]["waypoints"][0]
    assert math.hypot(waypoint["x_mm"] - 1234.5, waypoint["y_mm"] - 876.5) < 1e-6
    assert scene.state()["selected"] == 0
    # The message line says where on the wall it is; the label is its tube and elevation.
    assert [(n.title, n.body) for n in client.notes] == [
        ("Waypoint added", "rear · tube 82 · EL 32.377 m")
    ]
    assert waypoint["label"] == "tube 82 · EL 32.377 m"


def test_a_click_outside_the_feasible_area_is_refused_with_the_reason(
    scene: Any, client: FakeClient
) -> None:
    click(scene, client, 150.0, 150.0)
    assert scene.state()["draft"]["waypoints"] == []
    assert client.last.title == "Waypoint refused"
    assert "below the 5 N minimum" in client.last.body


def test_edits_from_the_panel_are_validated_and_undoable(scene: Any, client: FakeClient) -> None:
    click(scene, client, 1000.0, 800.0)
    scene.edit_waypoint(client, "dwell_s", float("nan"))
    assert "finite" in client.last.body
    scene.edit_waypoint(client, "label", "tube 3")
    assert scene.state()["draft"]["waypoints"][0]["label"] == "tube 3"
    scene.undo(client)
    assert scene.state()["draft"]["waypoints"][0]["label"] == "tube 79 · EL 32.300 m"
    scene.redo(client)
    assert scene.state()["draft"]["waypoints"][0]["label"] == "tube 3"
    scene.set_profile(client, v_max_mm_s=-3.0)
    assert "v_max must be" in client.last.body


def test_a_dragged_marker_moves_its_waypoint_when_released(scene: Any, client: FakeClient) -> None:
    click(scene, client, 1000.0, 800.0)
    scene.drag_waypoint(client, 0, "start", (1000.0, 800.0))
    scene.drag_waypoint(client, 0, "update", (1100.0, 850.0))
    assert scene.state()["draft"]["waypoints"][0]["x_mm"] == 1000.0  # not until released
    scene.drag_waypoint(client, 0, "end", (1100.0, 850.0))
    assert scene.state()["draft"]["waypoints"][0]["x_mm"] == 1100.0
    scene.drag_waypoint(client, 0, "end", (20.0, 20.0))
    assert "keep-out band" in client.last.body
    assert scene.state()["draft"]["waypoints"][0]["x_mm"] == 1100.0


def test_plan_then_dispatch_sends_exactly_the_previewed_plan(
    scene: Any, client: FakeClient, services: Any
) -> None:
    click(scene, client, 1000.0, 800.0)
    click(scene, client, 1500.0, 1000.0)
    scene.dispatch(client)
    assert "Plan preview first" in client.last.body
    scene.plan(client)
    preview = scene.state()["preview"]
    assert preview["feasible"] and preview["dispatchable"]
    assert services.plans.get(preview["plan_id"]).plan_id == preview["plan_id"]
    scene.dispatch(client)
    (sent,) = services.dispatcher.dispatched
    assert sent.plan_id == preview["plan_id"]


def test_a_changed_draft_must_be_planned_again(
    scene: Any, client: FakeClient, services: Any
) -> None:
    click(scene, client, 1000.0, 800.0)
    click(scene, client, 1500.0, 1000.0)
    scene.plan(client)
    click(scene, client, 900.0, 900.0)
    assert not scene.state()["preview"]["dispatchable"]
    scene.dispatch(client)
    assert "changed since the preview" in client.last.body
    assert services.dispatcher.dispatched == []


def test_an_infeasible_plan_is_drawn_with_its_violations_and_not_dispatched(
    scene: Any, client: FakeClient, services: Any
) -> None:
    click(scene, client, 300.0, 1000.0)
    click(scene, client, 1700.0, 1000.0)
    scene.set_profile(client, kind="trapezoid", v_max_mm_s=5000.0, a_max_mm_s2=50000.0)
    scene.plan(client)
    preview = scene.state()["preview"]
    assert not preview["feasible"]
    assert preview["violations"] and "segment 1" in preview["violations"][0]
    assert client.last.title == "Plan is infeasible"
    assert scene.view._bad.visible
    scene.dispatch(client)
    assert "breaks" in client.last.body
    assert services.dispatcher.dispatched == []


def test_run_and_drive_commands_reach_the_services(
    scene: Any, client: FakeClient, services: Any
) -> None:
    scene.run_command(client, "Pause")
    assert "no run is active" in client.last.body
    click(scene, client, 1000.0, 800.0)
    click(scene, client, 1500.0, 1000.0)
    scene.plan(client)
    scene.dispatch(client)
    for command in ("Pause", "Resume", "Abort"):
        scene.run_command(client, command)
    assert [c for c, _ in services.dispatcher.commands] == ["pause", "resume", "abort"]
    for command in ("Enable", "Home", "Fault reset"):
        scene.drive_command(client, command)
    names = [c for c, _ in services.dispatcher.commands]
    assert names[3:] == ["enable", "home", "fault_reset"]  # through the dispatcher's rules
    assert services.drive.calls == []
    scene.emergency_stop(client)
    assert services.dispatcher.estops == 1


def test_the_emergency_stop_falls_back_on_the_drive(
    scene: Any, client: FakeClient, services: Any
) -> None:
    def broken() -> None:
        raise RuntimeError("dispatcher thread is dead")

    services.dispatcher.emergency_stop = broken
    scene.emergency_stop(client)
    assert services.drive.calls == ["quick_stop"]


def test_save_open_and_replay_missions(scene: Any, client: FakeClient, services: Any) -> None:
    click(scene, client, 1000.0, 800.0)
    click(scene, client, 1500.0, 1000.0)
    scene.save_mission(client, "east wall")
    assert "letters, digits" in client.last.body
    scene.save_mission(client, "east_wall")
    assert client.last.title == "Mission saved"
    assert services.missions.get("east_wall").mission is not None
    scene.save_mission(client, "paper_example")
    assert "exists already" in client.last.body
    scene.open_mission(client, "paper_example", replay=True)
    state = scene.state()
    assert state["draft"]["name"] == "paper_example"
    assert len(state["draft"]["waypoints"]) == 6
    assert state["preview"]["dispatchable"]
    assert state["animation"]["playing"]
    scene.open_mission(client, "missing")
    assert "no mission named 'missing'" in client.last.body


def test_the_live_state_moves_the_platform_and_lists_the_run(scene: Any, services: Any) -> None:
    services.dispatcher.snapshot_value = {
        "drive": {"state": "operation_enabled", "homed": True, "x_mm": 800.0, "y_mm": 900.0},
        "run": {"run_id": "r1", "state": "running", "progress": 0.5, "mission_name": "m"},
    }
    state = scene._feed.poll_once()
    assert state is not None and state.position_mm == (800.0, 900.0)
    assert scene.view._live_platform.position == pytest.approx((0.8, 0.9, 0.006))
    assert "50 %" in scene.panel.live.content
    assert "%" not in scene.panel.status.content  # the progress is shown once
    assert "r1" in scene.panel.events.content


def test_a_run_too_short_to_be_seen_running_is_still_told_to_everyone(
    scene: Any, client: FakeClient, services: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    told: list[tuple[str, str]] = []
    monkeypatch.setattr(
        scene, "tell_all", lambda title, body, color="blue": told.append((title, body))
    )
    click(scene, client, 1000.0, 800.0)
    click(scene, client, 1500.0, 1000.0)
    scene.plan(client)
    scene.dispatch(client)
    run = services.dispatcher.run
    services.dispatcher.run = type(run)(**{**run.__dict__, "state": "completed"})
    services.dispatcher.snapshot_value = {"drive": {"state": "operation_enabled"}}  # no run
    scene._feed.poll_once()
    label = run_label(run.run_id, run.mission_name, None)
    assert run.mission_name.startswith("draft-")  # an unnamed draft is named by its time
    assert ("Run completed", f"run {label}") in told
    told.clear()
    scene._feed.poll_once()
    assert told == []  # told once


def test_a_run_that_ended_is_told_once_while_the_drive_comes_to_rest(
    scene: Any, client: FakeClient, services: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """After an abort the dispatcher keeps the ended run in its snapshot until the drive is
    at rest; every poll of that time sees it, and must not announce it again."""
    told: list[str] = []
    monkeypatch.setattr(scene, "tell_all", lambda title, body, color="blue": told.append(title))
    click(scene, client, 1000.0, 800.0)
    click(scene, client, 1500.0, 1000.0)
    scene.plan(client)
    scene.dispatch(client)
    run = services.dispatcher.run
    services.dispatcher.run = type(run)(**{**run.__dict__, "state": "aborted"})
    services.dispatcher.snapshot_value = {
        "drive": {"state": "quick_stop_active", "homed": True, "x_mm": 1200.0, "y_mm": 900.0},
        "run": {"run_id": run.run_id, "state": "aborted", "progress": 0.4, "mission_name": "m"},
    }
    for _ in range(5):
        scene._feed.poll_once()
    assert told.count("Run aborted") == 1


def test_an_unexpected_error_inside_an_action_is_logged_and_told_as_such(
    scene: Any, client: FakeClient, services: Any, caplog: pytest.LogCaptureFixture
) -> None:
    """A ValueError from deep inside (here the dispatcher) is a fault, not a refusal: it is
    logged with its traceback and the operator reads that something went wrong inside."""

    def broken(run_id: str) -> None:
        raise ValueError("the run table's index is out of step")

    click(scene, client, 1000.0, 800.0)
    click(scene, client, 1500.0, 1000.0)
    scene.plan(client)
    scene.dispatch(client)
    services.dispatcher.pause = broken
    with caplog.at_level("ERROR", logger="cdpr.scene"):
        scene.run_command(client, "Pause")
    assert client.last.title == "Run command refused"
    assert "something went wrong inside the console (ValueError)" in client.last.body
    assert "log has the details" in client.last.body
    assert "out of step" not in client.last.body  # the inside's words are for the log
    [record] = [r for r in caplog.records if r.levelname == "ERROR"]
    assert record.exc_info is not None and record.exc_info[0] is ValueError
    assert "out of step" in caplog.text and "Traceback" in caplog.text


def test_a_refusal_of_the_scene_is_told_and_not_logged_as_a_fault(
    scene: Any, client: FakeClient, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level("ERROR", logger="cdpr.scene"):
        scene.edit_waypoint(client, "dwell_s", 1.0)  # no waypoint selected: a DraftError
    assert "select a waypoint first" in client.last.body
    assert "something went wrong" not in client.last.body
    assert [r for r in caplog.records if r.levelname == "ERROR"] == []
