"""The scene's "Fastest order" action and its undo; the Run tab's continue offer, with the
console's real dispatcher and simulated drive."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from app.main import build_services, stop_services
from app.services import Services
from app.settings import Settings

from .conftest import FakeClient
from .test_scene import click

# Back and forth across the wall from a start on the left.
CROSSING = [(400.0, 800.0), (1600.0, 900.0), (500.0, 1000.0), (1500.0, 1100.0), (600.0, 700.0)]


def test_fastest_order_reorders_the_draft_says_before_and_after_and_undoes(
    scene: Any, client: FakeClient
) -> None:
    for x, y in CROSSING:
        click(scene, client, x, y)
    given = [w["label"] for w in scene.state()["draft"]["waypoints"]]
    scene.plan(client)
    before_s = scene.state()["preview"]["duration_s"]
    scene.fastest_order(client)
    note = client.last
    assert note.title == "Fastest order" and "saved" in note.body, note
    after = scene.state()
    labels = [w["label"] for w in after["draft"]["waypoints"]]
    assert labels[0] == given[0] and sorted(labels) == sorted(given) and labels != given
    assert f"{before_s:.2f} s before" in note.body
    assert after["preview"]["duration_s"] < before_s
    assert after["preview"]["dispatchable"]  # the preview is the reordered draft's plan
    assert f"{after['preview']['duration_s']:.2f} s after" in note.body
    scene.undo(client)
    assert [w["label"] for w in scene.state()["draft"]["waypoints"]] == given
    scene.redo(client)
    assert [w["label"] for w in scene.state()["draft"]["waypoints"]] == labels
    scene.fastest_order(client)  # once more: nothing to gain, and no edit in the history
    assert "already the fastest" in client.last.body
    scene.undo(client)
    assert [w["label"] for w in scene.state()["draft"]["waypoints"]] == given


def test_fastest_order_of_an_empty_draft_is_refused_in_words(
    scene: Any, client: FakeClient
) -> None:
    scene.fastest_order(client)
    assert "no waypoints" in client.last.body
    assert not scene.state()["draft"]["can_undo"]


def test_compare_profiles_names_the_fastest_to_a_sharp_picture(
    scene: Any, client: FakeClient
) -> None:
    scene.compare_profiles(client)
    assert "press Plan preview first" in client.last.body
    for x, y in CROSSING[:3]:
        click(scene, client, x, y)
    scene.plan(client)
    scene.compare_profiles(client)
    note = client.last
    assert note.title == "Compare profiles", note
    assert "reaches the last sharp picture first" in note.body, note.body
    assert "(this plan " in note.body


@pytest.fixture
def real(settings: Settings) -> Iterator[tuple[Any, Services]]:
    """A scene over the console's own services: the real dispatcher, simulated drive."""
    from app.scene import Scene

    services = build_services(settings)
    services.dispatcher.start()
    started = Scene(services)
    started.start()
    services.scene = started
    try:
        yield started, services
    finally:
        stop_services(services)


def test_the_run_tab_offers_to_continue_a_faulted_run_and_continues_it(
    real: tuple[Any, Services],
) -> None:
    scene, services = real
    client = FakeClient(scene=scene, seen=len(scene.state()["told"]))
    dispatcher = services.dispatcher
    for x, y in CROSSING:
        click(scene, client, x, y)
    for i in range(1, 5):
        scene.select_waypoint(client, i)
        scene.edit_waypoint(client, "dwell_s", 8.0)
    scene.plan(client)
    dispatcher.enable()
    dispatcher.home()
    scene.dispatch(client)
    run_id = dispatcher.current_run().run_id
    deadline = time.monotonic() + 30
    while not any(e["kind"] == "capture" for e in dispatcher.events(run_id)):
        assert time.monotonic() < deadline
        time.sleep(0.002)
    services.drive.inject_fault("slack_cable")
    assert dispatcher.wait(run_id).state == "faulted"
    left = dispatcher.report(run_id)["continuation"]["n_left"]
    assert 0 < left < 5  # the first waypoint has the default dwell: a defect too
    deadline = time.monotonic() + 10
    while True:
        try:
            dispatcher.fault_reset()
            break
        except Exception:  # still in its fault reaction, or coming to rest
            assert time.monotonic() < deadline
            time.sleep(0.02)
    dispatcher.enable()
    dispatcher.home()
    scene.refresh_lists(client)
    button = scene.panel.continue_button
    assert button.visible and button.label == f"Continue: {left} of 5 defects left"
    scene.continue_run(client)
    new = dispatcher.current_run()
    assert new is not None and new.run_id != run_id, client.notes
    assert dispatcher.wait(new.run_id).state == "completed"
    assert dispatcher.report(run_id)["continued_by"] == new.run_id
    scene.refresh_lists(client)
    assert not scene.panel.continue_button.visible


def test_a_reorder_names_every_waypoint_once_and_keeps_the_first_first(robot: Any) -> None:
    from app.scene.draft import Draft, DraftError

    draft = Draft(robot)
    for x, y in CROSSING[:3]:
        draft.add(x, y)
    for bad, words in (
        ([0, 1], "every one of the 3"),
        ([0, 1, 1], "every one of the 3"),
        ([0, 1, True], "every one of the 3"),
        ([1, 0, 2], "first waypoint stays first"),
        ("012", "every one of the 3"),
    ):
        with pytest.raises(DraftError, match=words):
            draft.reorder(bad)
    draft.reorder([0, 2, 1])
    assert [w.label for w in draft.state.waypoints] == ["D1", "D3", "D2"]
    draft.undo()
    assert [w.label for w in draft.state.waypoints] == ["D1", "D2", "D3"]
