"""The scene in the plant's terms: the wall around the frame with tube numbers and an
elevation scale, a click's address, typed tube and elevation, and a move of the frame."""

from __future__ import annotations

from typing import Any

import pytest

from cdpr_core import Station, wall_to_frame_mm
from tests.app.scene.conftest import FakeClient
from tests.app.scene.test_scene import click


def _labels(scene: Any) -> dict[str, str]:
    """Every label node in viser's scene, by name: what the browser draws."""
    nodes = scene.server.scene._handle_from_node_name
    return {name: h.text for name, h in nodes.items() if hasattr(h, "text")}


def test_the_wall_carries_tube_numbers_an_elevation_scale_and_the_station(scene: Any) -> None:
    labels = _labels(scene)
    tubes = {int(t) for n, t in labels.items() if n.startswith("/wall/tube_numbers/")}
    # 3 m each side of the frame at u 5..7 m: tubes 27..131, every fifth numbered.
    assert {30, 70, 90, 130} <= tubes and all(t % 5 == 0 for t in tubes)
    assert 25 not in tubes and 135 not in tubes
    scale = {t for n, t in labels.items() if n.startswith("/wall/elevation_scale/")}
    assert {"EL 31.5 m", "EL 32.0 m", "EL 33.0 m"} <= scale
    assert labels["/station/label"].startswith("station: rear wall, P1 at u 5.000 m, EL 31.500 m")


def test_a_refused_click_still_says_where_it_was(scene: Any, client: FakeClient) -> None:
    click(scene, client, 150.0, 150.0)
    assert client.last.title == "Waypoint refused"
    assert client.last.body.startswith(
        "rear · tube 68 · EL 31.650 m: the platform cannot hold still there"
    )


def test_a_typed_tube_and_elevation_move_the_selected_waypoint(
    scene: Any, client: FakeClient, services: Any
) -> None:
    click(scene, client, 1000.0, 800.0)
    scene.edit_address(client, 85, 32.6)
    point = scene.state()["draft"]["waypoints"][0]
    x, y = wall_to_frame_mm(services.plant.plant, "rear", 85, 32_600.0)
    assert (point["x_mm"], point["y_mm"]) == pytest.approx((x, y))
    assert "| 85 | 32.600 |" in scene.panel.waypoint_table.content  # tube and EL beside x/y
    assert scene.panel.tube.value == 85 and scene.panel.elevation_m.value == 32.6
    scene.edit_address(client, 400, 32.6)
    assert "tube 400 is not on the rear wall" in client.last.body
    assert scene.state()["draft"]["waypoints"][0]["x_mm"] == pytest.approx(x)  # kept


def test_a_move_of_the_frame_redraws_the_wall_and_says_so(scene: Any, services: Any) -> None:
    version = services.plant.version
    services.plant.move(
        Station(wall="rear", frame_origin_u_mm=1000, frame_origin_elevation_mm=8500), version
    )
    labels = _labels(scene)
    assert labels["/station/label"].startswith("station: rear wall, P1 at u 1.000 m, EL 8.500 m")
    assert "EL 8.0 m" in labels.values()  # the scale stops at the wall's bottom
    assert scene.state()["told_everyone"][-1]["title"] == "Frame moved"
