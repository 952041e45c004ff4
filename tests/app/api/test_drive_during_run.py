"""The drive's commands over REST while a run holds the drive: enable and home refused in
words, disable ends the run as an abort does, and a home sent together with a dispatch
cannot slip in between the run's queueing and its start."""

from __future__ import annotations

import threading
import time
from typing import Any

import httpx
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings

from .conftest import OPERATOR, VIEWER, serving

# A long dwell keeps the run going while the test acts, even on the simulated clock.
LONG = {
    "name": "long dwell",
    "waypoints": [
        {"x_mm": 1000, "y_mm": 1000},
        {"x_mm": 1200, "y_mm": 1000, "dwell_s": 600, "label": "tube 1"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 150, "a_max_mm_s2": 300},
}
# Starts where homing puts the platform and ends elsewhere, so each dispatch after the first
# needs an approach from where the last one ended: a home slipped in after the dispatch
# would make the drive believe it is at the start while the approach begins 60 mm away.
SHORT = {
    "name": "short hop",
    "waypoints": [{"x_mm": 1000, "y_mm": 1000}, {"x_mm": 1060, "y_mm": 1000}],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 150, "a_max_mm_s2": 300},
}
ENDED = ("completed", "aborted", "faulted", "interrupted")


def _post(client: Any, path: str, **kwargs: Any) -> Any:
    return client.post(f"/api/v1{path}", headers=OPERATOR, **kwargs)


def _ready(client: Any) -> None:
    for action in ("enable", "home"):
        r = _post(client, f"/drive/{action}")
        assert r.status_code == 200, r.json()


def _plan(client: Any, mission: dict[str, Any]) -> str:
    r = _post(client, "/plans", json={"mission": mission})
    assert r.status_code == 201, r.json()
    return str(r.json()["plan_id"])


def _run(client: Any, run_id: str) -> dict[str, Any]:
    run: dict[str, Any] = client.get(f"/api/v1/runs/{run_id}", headers=VIEWER).json()
    return run


def _until(what: Any, timeout_s: float = 20.0) -> Any:
    deadline = time.monotonic() + timeout_s
    while not (result := what()):
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.01)
    return result


def test_home_and_enable_are_409_during_a_run_and_disable_aborts_it(client: TestClient) -> None:
    _ready(client)
    run_id = _post(client, "/runs", json={"plan_id": _plan(client, LONG)}).json()["run_id"]
    _until(lambda: _run(client, run_id)["state"] == "running")
    paused = _post(client, f"/runs/{run_id}/pause")
    assert paused.status_code == 200, paused.json()
    _until(lambda: client.get("/api/v1/drive", headers=VIEWER).json()["at_rest"])
    for action, done in (("home", "homed"), ("enable", "enabled")):
        r = _post(client, f"/drive/{action}")
        assert r.status_code == 409 and r.headers["content-type"] == "application/problem+json"
        assert r.json()["detail"].startswith(
            f"run {run_id} is paused: the drive cannot be {done} during a run"
        )
        assert r.json()["run_id"] == run_id
    r = _post(client, "/drive/disable")
    assert r.status_code == 200
    run = _run(client, run_id)
    assert run["state"] == "aborted"
    assert run["reason"] == "drive disabled by the operator during the run"
    _until(lambda: client.get("/api/v1/drive", headers=VIEWER).json()["state"]
           == "switch_on_disabled")  # fmt: skip
    events = client.get(f"/api/v1/runs/{run_id}/events", headers=VIEWER).json()["events"]
    messages = [e["message"] for e in events]
    assert "drive disabled by the operator during the run" in messages
    _until(lambda: _post(client, "/drive/enable").status_code == 200)  # released at rest


def _together(base: str, plan_id: str) -> tuple[httpx.Response, httpx.Response]:
    """POST /runs and POST /drive/home released at the same moment, on two connections."""
    barrier = threading.Barrier(2)
    answers: dict[str, httpx.Response] = {}

    def send(name: str, path: str, body: Any) -> None:
        with httpx.Client(base_url=base, timeout=30) as own:
            barrier.wait()
            answers[name] = own.post(f"/api/v1{path}", json=body, headers=OPERATOR)

    threads = [
        threading.Thread(target=send, args=("run", "/runs", {"plan_id": plan_id})),
        threading.Thread(target=send, args=("home", "/drive/home", None)),
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return answers["run"], answers["home"]


def _ended(client: Any, run_id: str) -> dict[str, Any] | None:
    run = _run(client, run_id)
    return run if run["state"] in ENDED else None


def test_a_home_sent_with_a_dispatch_never_faults_the_run(settings: Settings) -> None:
    realtime = settings.model_copy(update={"clock": "realtime"})
    with (
        serving(create_app(realtime), log_level="warning") as port,
        httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as client,
    ):
        _ready(client)
        plan_id = _plan(client, SHORT)
        for _ in range(4):
            dispatched, home = _together(f"http://127.0.0.1:{port}", plan_id)
            assert dispatched.status_code == 202, dispatched.text
            # Either the home came first (the run starts from home), or it was refused.
            assert home.status_code in (200, 409), home.text
            if home.status_code == 409:
                assert "cannot be homed during a run" in home.json()["detail"]
            run_id = dispatched.json()["run_id"]
            run = _until(lambda run_id=run_id: _ended(client, run_id))
            assert run["state"] == "completed", run["reason"]
