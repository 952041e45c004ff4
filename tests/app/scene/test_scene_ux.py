"""What the scene shows and says matches the current draft, run or replay (issue 18), with a
real viser server in-process and the fake dispatcher: cheaper than a browser for all that the
server decides."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from app.scene.console import NO_PLAN_MD
from tests.app.scene.conftest import FakeClient, FakeRun
from tests.app.scene.test_scene import click

ROOT = Path(__file__).resolve().parents[3]
READY = {"state": "operation_enabled", "homed": True, "x_mm": 1000.0, "y_mm": 1000.0}


def live(scene: Any, services: Any, drive: dict[str, Any], **snapshot: Any) -> None:
    services.dispatcher.snapshot_value = {"drive": drive, **snapshot}
    assert scene._feed.poll_once() is not None


def plan_two(scene: Any, client: FakeClient) -> None:
    click(scene, client, 1000.0, 800.0)
    click(scene, client, 1500.0, 1000.0)
    scene.plan(client)


def replay(scene: Any, client: FakeClient, services: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """Replay a past run: the fake dispatcher's telemetry as the measured path."""
    mission = json.loads((ROOT / "missions" / "paper_example.json").read_text())
    monkeypatch.setattr(
        services, "runs", SimpleNamespace(run_record=lambda _: {"mission": mission})
    )
    services.dispatcher.run = FakeRun("past1", "p", "paper_example", state="completed")
    scene.replay_run(client, "past1")
    assert scene.state()["replayed_points"] == 20, client.notes


def test_clear_all_leaves_nothing_of_a_replay_or_a_run_behind(
    scene: Any, client: FakeClient, services: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    replay(scene, client, services, monkeypatch)
    assert "Replaying run" in scene.panel.replay_info.content
    # a run seen by the live feed grows a measured path, and then ends
    services.dispatcher.run = FakeRun("r9", "p", "m", state="running")
    for x in (1000.0, 1050.0, 1100.0):
        live(scene, services, {**READY, "x_mm": x}, run={"run_id": "r9", "state": "running"})
    assert scene.state()["measured_points"] == 3
    services.dispatcher.run = FakeRun("r9", "p", "m", state="completed")
    live(scene, services, READY)
    scene.clear_waypoints(client)
    state = scene.state()
    assert state["preview"] is None and state["replay"] is None
    assert state["replayed_points"] == 0 and state["measured_points"] == 0
    assert not scene.view._measured.visible and not scene.view._replayed.visible
    assert scene.panel.replay_info.content == ""
    assert scene.panel.summary.content == NO_PLAN_MD
    assert scene.panel.label.value == "" and scene.panel.delete.disabled  # no old fields


def test_an_active_runs_measured_path_outlives_clear_all(
    scene: Any, client: FakeClient, services: Any
) -> None:
    services.dispatcher.run = FakeRun("r5", "p", "m", state="running")
    for x in (1000.0, 1050.0):
        live(scene, services, {**READY, "x_mm": x}, run={"run_id": "r5", "state": "running"})
    scene.clear_waypoints(client)
    assert scene.state()["measured_points"] == 2  # the robot is still on it


def test_opening_a_mission_drops_the_replay(
    scene: Any, client: FakeClient, services: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    replay(scene, client, services, monkeypatch)
    scene.open_mission(client, "paper_example", replay=False)
    assert scene.state()["replayed_points"] == 0
    assert scene.panel.replay_info.content == ""


def test_the_replay_text_says_when_the_replay_has_ended(
    scene: Any, client: FakeClient, services: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    replay(scene, client, services, monkeypatch)
    scene._player.pause()
    scene.seek(client, 1e9)  # to the end
    text = scene.panel.replay_info.content
    assert text.startswith("Replay ended") and "Replaying" not in text


@pytest.mark.parametrize(
    ("drive", "extra", "words", "step"),
    [
        ({"state": "switch_on_disabled"}, {}, "Drive off", "<b>Enable</b> → Home"),
        ({"state": "operation_enabled"}, {}, "Ready, not homed", "Enable → <b>Home</b>"),
        (READY, {}, "Ready", "Home → <b>Dispatch</b>"),
        ({"state": "quick_stop_active"}, {}, "Stopping", "wait until"),
        ({"state": "fault", "fault": "L3 jammed"}, {}, "Fault: L3 jammed", "Fault reset"),
        (
            {"state": "switch_on_disabled"},
            {"estop_latched_at": "2026-12-18T10:00:00.000+00:00"},
            "Emergency stop latched",
            "Acknowledge",
        ),
    ],
)
def test_the_drive_is_shown_in_words_with_the_next_step(
    scene: Any, services: Any, drive: dict[str, Any], extra: dict[str, Any], words: str, step: str
) -> None:
    live(scene, services, drive, **extra)
    status = scene.panel.status.content
    assert f"<b>{words}</b>" in status, status
    assert step in status
    assert f"CiA 402 state: {drive['state']}" in status  # the CiA 402 name: a tooltip


def test_dispatch_is_disabled_with_the_reason_until_the_dispatcher_would_take_it(
    scene: Any, client: FakeClient, services: Any
) -> None:
    panel = scene.panel
    assert panel.dispatch_button.disabled and "Plan preview" in panel.dispatch_reason.content
    plan_two(scene, client)
    live(scene, services, {"state": "switch_on_disabled"})
    assert panel.dispatch_button.disabled and "Enable" in panel.dispatch_reason.content
    live(scene, services, {"state": "operation_enabled"})
    assert panel.dispatch_button.disabled and "Home" in panel.dispatch_reason.content
    live(scene, services, READY)
    assert not panel.dispatch_button.disabled and panel.dispatch_reason.content == ""
    click(scene, client, 1200.0, 1100.0)  # the draft changed since the preview
    assert panel.dispatch_button.disabled and "changed" in panel.dispatch_reason.content


def test_the_run_shows_one_progress_figure_the_dispatchers(
    scene: Any, client: FakeClient, services: Any
) -> None:
    plan_two(scene, client)
    live(scene, services, READY)
    scene.dispatch(client)
    run = services.dispatcher.run
    services.dispatcher.run = FakeRun(run.run_id, run.plan_id, run.mission_name, "running", 0.153)
    live(scene, services, READY, run={"run_id": run.run_id, "state": "running", "progress": 0.153})
    panel = scene.panel
    texts = [panel.status.content, panel.live.content, panel.events.content]
    figures = [t.count("%") for t in texts]
    assert figures == [0, 1, 0], texts
    assert "15 %" in panel.live.content
    rest = services.dispatcher.get_run(run.run_id).progress  # what GET /runs/{id} says
    assert panel.progress.value == pytest.approx(100 * rest)


def test_the_approach_leg_is_called_approach(
    scene: Any, client: FakeClient, services: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    queued = {"t_s": 0.0, "kind": "state", "message": "queued", "data": {"approach_mm": 250.0}}
    monkeypatch.setattr(services.dispatcher, "events", lambda run_id: [queued])
    services.dispatcher.run = FakeRun("r2", "p", "m", state="running")
    live(scene, services, READY, run={"run_id": "r2", "state": "running", "progress": 0.0})
    assert "approach" in scene.panel.live.content and "%" not in scene.panel.live.content
    live(scene, services, READY, run={"run_id": "r2", "state": "running", "progress": 0.2})
    assert "20 %" in scene.panel.live.content and "approach" not in scene.panel.live.content


def test_a_latched_stop_is_shown_until_acknowledged_through_the_dispatcher(
    scene: Any, client: FakeClient, services: Any
) -> None:
    scene.emergency_stop(client)
    dispatcher = services.dispatcher
    dispatcher.estop_latched_at = "2026-12-18T10:00:00.000+00:00"  # as the real one latches
    live(
        scene,
        services,
        {"state": "switch_on_disabled"},
        estop_latched_at=dispatcher.estop_latched_at,
    )
    assert scene.panel.acknowledge.visible
    assert "Emergency stop latched" in scene.panel.status.content
    scene.acknowledge_estop(client)
    assert ("fault_reset", "") in dispatcher.commands
    live(scene, services, {"state": "switch_on_disabled"}, estop_latched_at=None)
    assert not scene.panel.acknowledge.visible
    assert "Drive off" in scene.panel.status.content


def test_messages_go_to_the_panel_line_and_only_rare_events_pop_up(
    scene: Any, client: FakeClient, services: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    popups: list[str] = []
    viewer = SimpleNamespace(add_notification=lambda title, body, **_: popups.append(title))
    monkeypatch.setattr(scene.server, "get_clients", lambda: {1: viewer})
    click(scene, client, 150.0, 150.0)  # refused: a slack cable
    assert "below the 5 N minimum" in scene.panel.message.content
    assert client.popups == [] and popups == []
    scene.emergency_stop(client)
    assert popups == ["EMERGENCY STOP"]
    monkeypatch.undo()
    message = scene.state()["message"]
    scene._clear_message({"title": "older"})  # an older message's timer clears nothing
    assert scene.state()["message"] is message
    scene._clear_message(message)  # its own timer clears it
    assert scene.state()["message"] is None
    assert "EMERGENCY" not in scene.panel.message.content


def test_the_waypoint_editor_is_disabled_with_nothing_selected(
    scene: Any, client: FakeClient
) -> None:
    panel = scene.panel
    editor = (
        panel.label,
        panel.x_mm,
        panel.y_mm,
        panel.dwell_s,
        panel.delete,
        panel.up,
        panel.down,
    )
    assert all(h.disabled for h in editor)
    click(scene, client, 1000.0, 800.0)
    assert not panel.delete.disabled and not panel.x_mm.disabled
    scene.clear_waypoints(client)
    assert all(h.disabled for h in editor)


def test_an_unnamed_draft_is_named_by_its_time_and_runs_read_alike(
    scene: Any, client: FakeClient, services: Any
) -> None:
    plan_two(scene, client)
    name = scene.state()["draft"]["name"]
    assert name.startswith("draft-") and len(name) == len("draft-20261218-1155")
    live(scene, services, READY)
    scene.dispatch(client)
    run = services.dispatcher.run
    assert run.mission_name == name
    scene._refresh_lists()
    (option,) = scene.panel.runs.options
    assert name in option and f" · {run.run_id[:8]}" in option


def test_the_map_is_not_clickable_the_target_behind_the_membrane_is(scene: Any) -> None:
    """viser outlines a hovered clickable node: on the flat map that tinted all of it."""
    view = scene.view
    assert not view._workspace._impl.click_cb
    assert view._click_target._impl.click_cb
    target_z = view._click_target.vertices[:, 2]
    assert float(target_z.max()) < -0.015  # behind the membrane, which hides its outline


def test_a_closed_loops_end_label_does_not_sit_on_its_start_label(
    scene: Any, client: FakeClient
) -> None:
    for x, y in ((1000.0, 800.0), (1400.0, 900.0), (1000.0, 800.0)):
        scene.draft.add(x, y)
    anchors = [anchor for _, anchor in scene.view._labels]
    assert anchors[0] != anchors[2]
