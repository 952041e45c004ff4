"""The drive's routes answer with named wire models: the JSON clients have always read, the
backend in use, the drive's refusals as 409 problems, clean operation ids."""

from __future__ import annotations

import json
import uuid
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.api.drive_models import DriveOut, TelemetryFrame
from app.drive import SimulatedDrive
from app.drive.backend import DriveBackend
from app.drive.canopen.master import CanopenDrive
from app.drive.status_words import drive_status
from app.main import create_app
from app.settings import Settings

from .conftest import OPERATOR, VIEWER

DRIVE_ROUTES = {
    ("post", "/api/v1/estop"): ("emergency_stop", "EstopAccepted"),
    ("get", "/api/v1/drive"): ("get_drive", "DriveOut"),
    ("post", "/api/v1/drive/enable"): ("enable_drive", "DriveOut"),
    ("post", "/api/v1/drive/disable"): ("disable_drive", "DriveOut"),
    ("post", "/api/v1/drive/home"): ("home_drive", "DriveOut"),
    ("post", "/api/v1/drive/reset"): ("reset_drive", "DriveOut"),
    ("post", "/api/v1/drive/sim/faults"): ("inject_drive_fault", "DriveOut"),
}


def test_every_drive_route_has_a_clean_id_and_a_named_answer(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    for (method, path), (operation_id, model) in DRIVE_ROUTES.items():
        operation = paths[path][method]
        assert operation["operationId"] == operation_id
        ok = operation["responses"]["202" if path.endswith("estop") else "200"]
        schema = ok["content"]["application/json"]["schema"]
        assert schema == {"$ref": f"#/components/schemas/{model}"}


def test_get_drive_says_it_is_the_simulator_and_keeps_the_telemetry_json(
    client: TestClient,
) -> None:
    answer = client.get("/api/v1/drive", headers=VIEWER).json()
    services = client.app.state.services  # type: ignore[attr-defined]
    telemetry = services.drive.telemetry()
    # Every field of before, with the values of before: the drive's own JSON.
    for key, value in telemetry.to_dict().items():
        assert answer[key] == value, key
    assert answer["status"] == drive_status(telemetry, None).to_dict()
    assert answer["estop_latched_at"] is None
    assert answer["backend"] == {
        "kind": "simulated",
        "description": "simulated drive (the winch physics, in software: no hardware)",
        "fault_injection": True,
        "interface": None,
        "channel": None,
        "cycle_period_ms": None,
        "nodes": [],
        "twin": False,
    }
    # The in-process tests run the cycle in the console's thread (tests/support/settings.py).
    assert answer["link"] == {
        "runs_in": "thread", "paced": False, "pid": None, "starts": 1, "lost": None
    }  # fmt: skip
    DriveOut.model_validate(answer)


def test_a_drive_refusal_is_a_409_problem_with_its_words_and_fields(client: TestClient) -> None:
    r = client.post("/api/v1/drive/home", headers=OPERATOR)  # not enabled yet
    assert r.status_code == 409
    assert r.headers["content-type"] == "application/problem+json"
    body = r.json()
    assert body["title"] == "Conflict"
    assert body["detail"] == "the drive is switch_on_disabled: enable it before homing"
    assert body["drive_state"] == "switch_on_disabled"


def test_the_telemetry_frame_is_the_snapshot_made_json_at_the_socket(
    client: TestClient,
) -> None:
    client.post("/api/v1/drive/enable", headers=OPERATOR)
    with client.websocket_connect("/api/v1/telemetry?token=view-token") as ws:
        frame: dict[str, Any] = json.loads(ws.receive_text())
    assert list(frame) == [
        "at", "drive", "run_id", "run_state", "progress", "run", "cadence",
        "estop_latched_at", "status", "sent_at_s",
    ]  # fmt: skip
    services = client.app.state.services  # type: ignore[attr-defined]
    assert set(frame["drive"]) == set(services.drive.telemetry().to_dict())
    assert frame["drive"]["state"] == "operation_enabled" and frame["drive"]["motion"] == "hold"
    assert frame["cadence"] == services.dispatcher.cadence().to_dict()
    assert frame["status"]["label"] == "Ready, not homed" and frame["run"] is None
    TelemetryFrame.model_validate({k: v for k, v in frame.items() if k != "sent_at_s"})


class _DriveWithoutSimulator(SimulatedDrive):
    """Stands in for a drive on a real bus: the console cannot inject faults into it."""

    @property
    def fault_injector(self) -> None:
        return None

    def backend(self) -> DriveBackend:
        return DriveBackend("canopen", "CiA 402 over CANopen on socketcan:can0", False)


def test_a_drive_with_nothing_to_inject_into_says_so_in_words(client: TestClient) -> None:
    services = client.app.state.services  # type: ignore[attr-defined]
    services.drive = _DriveWithoutSimulator(services.robot)
    r = client.post("/api/v1/drive/sim/faults", json={"kind": "overload"}, headers=OPERATOR)
    assert r.status_code == 409
    body = r.json()
    assert body["title"] == "Fault injection not available on this drive"
    assert body["detail"].startswith(
        "this console drives CiA 402 over CANopen on socketcan:can0: there is no simulator"
    )
    assert body["backend"] == "canopen"
    assert services.drive.injected_faults == ()  # nothing was injected behind its back


@pytest.fixture
def canopen_settings(settings: Settings) -> Settings:
    channel = f"api-{uuid.uuid4().hex[:8]}"  # no other test hears this bus
    return settings.model_copy(update={"drive": "canopen", "can_channel": channel})


def test_get_drive_names_the_can_bus_and_each_node_and_stopping_leaves_the_bus(
    canopen_settings: Settings,
) -> None:
    with TestClient(create_app(canopen_settings)) as client:
        drive = client.app.state.services.drive  # type: ignore[attr-defined]
        assert isinstance(drive, CanopenDrive)
        backend = client.get("/api/v1/drive", headers=VIEWER).json()["backend"]
        assert backend["kind"] == "canopen" and backend["twin"] and backend["fault_injection"]
        assert (backend["interface"], backend["channel"]) == (
            "virtual",
            canopen_settings.can_channel,
        )
        assert backend["cycle_period_ms"] == pytest.approx(canopen_settings.can_cycle_period_ms)
        assert backend["nodes"] == [
            {"node_id": 2, "axis": "L2", "nmt_state": "OPERATIONAL"},
            {"node_id": 3, "axis": "L3", "nmt_state": "OPERATIONAL"},
        ]
        assert "node 2 (L2) OPERATIONAL, node 3 (L3) OPERATIONAL" in backend["description"]
        twin = drive.twin
        assert twin is not None
        r = client.post("/api/v1/drive/sim/faults", json={"kind": "overload"}, headers=OPERATOR)
        assert r.status_code == 200 and twin.sim.injected_faults == ("overload",)
    # stop_services closed the link: off the bus, the twin it started stopped with it
    assert not drive.started and drive.network.bus is None
    assert drive.twin is None and twin.network.bus is None
