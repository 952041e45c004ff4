"""POST /runs/{id}/continue: a new run over the defects a stopped run did not capture.

A run is faulted mid-way with the simulated drive's fault injection, continued, and the
continuation is checked against what was left: exactly those defects, in the same order,
linked both ways, with the old report saying which run captured each defect, also after
the console restarted. Then every refusal."""

from __future__ import annotations

import time
from typing import Any

from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings

from .conftest import OPERATOR, VIEWER
from .test_runs_api import _ready, _wait_end

# Six defects across the middle of the wall with long dwells: a fault after the first
# stored picture leaves several (8 s of dwell each to inject it).
LABELS = [f"tube {k}" for k in range(1, 7)]
SIX: dict[str, Any] = {
    "name": "six",
    "waypoints": [{"x_mm": 1000, "y_mm": 900}]
    + [
        {"x_mm": x, "y_mm": y, "dwell_s": 8.0, "label": label}
        for (x, y), label in zip(
            [(700, 800), (1300, 800), (700, 1000), (1300, 1000), (900, 700), (1100, 1100)],
            LABELS,
            strict=True,
        )
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 300},
}


def _captures(client: TestClient, run_id: str) -> int:
    """Pictures taken: the arrival's event comes before the platform settles, the shutter
    after it (app/runs/settle_watch.py: the row has its settle_s then), so a fault at the
    event would leave no picture."""
    r = client.get(f"/api/v1/runs/{run_id}/captures", headers=VIEWER)
    return sum(c["settle_s"] is not None for c in r.json()["captures"])


def _faulted_mid_way(client: TestClient, mission: dict[str, Any] = SIX) -> str:
    """A run of ``mission`` faulted after its first capture, with the drive ready again;
    tried again if a loaded machine let the run end before the fault came (the simulated
    clock runs as fast as it can)."""
    r = client.post("/api/v1/plans", json={"mission": mission}, headers=OPERATOR)
    assert r.status_code == 201, r.json()
    for _ in range(3):
        _ready(client)
        run_id = client.post(
            "/api/v1/runs", json={"plan_id": r.json()["plan_id"]}, headers=OPERATOR
        ).json()["run_id"]
        deadline = time.monotonic() + 30
        while _captures(client, run_id) < 1:
            assert time.monotonic() < deadline, "the run never captured"
            time.sleep(0.002)
        client.post("/api/v1/drive/sim/faults", json={"kind": "slack_cable"}, headers=OPERATOR)
        state = _wait_end(client, run_id)["state"]
        deadline = time.monotonic() + 30  # a loaded machine: the stop takes its time
        while (reset := client.post("/api/v1/drive/reset", headers=OPERATOR)).status_code != 200:
            assert time.monotonic() < deadline, f"the drive was never reset: {reset.json()}"
            time.sleep(0.01)
        _ready(client)
        if state == "faulted":
            return str(run_id)
    raise AssertionError("three runs ended before their fault")


def _report(client: TestClient, run_id: str) -> dict[str, Any]:
    r = client.get(f"/api/v1/runs/{run_id}/report", headers=VIEWER)
    assert r.status_code == 200
    report: dict[str, Any] = r.json()
    return report


def _continue(client: TestClient, run_id: str, key: str | None = None, **body: Any) -> Any:
    headers = {**OPERATOR, **({"Idempotency-Key": key} if key else {})}
    return client.post(f"/api/v1/runs/{run_id}/continue", json=body, headers=headers)


def test_a_faulted_run_is_continued_over_exactly_the_defects_left_and_linked(
    settings: Settings,
) -> None:
    with TestClient(create_app(settings)) as client:
        old = _faulted_mid_way(client)
        before = _report(client, old)
        left = [d["label"] for d in before["defects"] if d["status"] != "captured"]
        captured = [d["label"] for d in before["defects"] if d["status"] == "captured"]
        assert captured and left, before["defects"]
        offer = before["continuation"]
        assert offer == {"n_left": len(left), "n_defects": 6, "possible": True, "why_not": None}

        r = _continue(client, old, key="mes-continue-1")
        assert r.status_code == 202, r.json()
        new = r.json()
        assert new["continues"] == old and new["run_id"] != old
        again = _continue(client, old, key="mes-continue-1")  # a retried call: the same run
        assert again.status_code == 202 and again.json()["run_id"] == new["run_id"]
        assert again.headers["Idempotent-Replayed"] == "true"
        assert _wait_end(client, new["run_id"])["state"] == "completed"

        after = _report(client, new["run_id"])
        assert [d["label"] for d in after["defects"]] == left  # the same order
        assert all(d["status"] == "captured" for d in after["defects"])
        # From where the platform was (homed again after the fault), not the old start.
        plan = client.get(f"/api/v1/plans/{new['plan_id']}", headers=VIEWER).json()
        home = client.app.state.services.robot.home_mm  # type: ignore[attr-defined]
        assert plan["segments"][0]["start_mm"] == [float(v) for v in home]
        old_report = _report(client, old)
        where = {d["label"]: d["captured_in_run"] for d in old_report["defects"]}
        assert where == {label: (old if label in captured else new["run_id"]) for label in LABELS}
        assert old_report["continued_by"] == new["run_id"]
        assert old_report["continuation"]["possible"] is False
        assert (
            client.get(f"/api/v1/runs/{old}", headers=VIEWER).json()["continued_by"]
            == (new["run_id"])
        )
        twice = _continue(client, old)
        assert twice.status_code == 409 and "continued already" in twice.json()["detail"]

    with TestClient(create_app(settings)) as client:  # the console restarted
        runs = {r["run_id"]: r for r in client.get("/api/v1/runs", headers=VIEWER).json()["runs"]}
        assert runs[old]["continued_by"] == new["run_id"]
        assert runs[new["run_id"]]["continues"] == old
        where = {d["label"]: d["captured_in_run"] for d in _report(client, old)["defects"]}
        assert where == {label: (old if label in captured else new["run_id"]) for label in LABELS}


def test_an_interrupted_run_is_continued_after_a_restart(settings: Settings) -> None:
    slow = settings.model_copy(update={"clock": "realtime"})
    with TestClient(create_app(slow)) as client:
        _ready(client)
        plan_id = client.post("/api/v1/plans", json={"mission": SIX}, headers=OPERATOR).json()[
            "plan_id"
        ]
        run_id = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR).json()[
            "run_id"
        ]
        time.sleep(0.3)  # under way, nothing captured yet (the first dwell is seconds away)
    with TestClient(create_app(settings)) as client:
        assert client.get(f"/api/v1/runs/{run_id}", headers=VIEWER).json()["state"] == (
            "interrupted"
        )
        assert _report(client, run_id)["continuation"]["n_left"] == 6
        _ready(client)
        r = _continue(client, run_id)
        assert r.status_code == 202, r.json()
        assert _wait_end(client, r.json()["run_id"])["state"] == "completed"
        assert [d["label"] for d in _report(client, r.json()["run_id"])["defects"]] == LABELS


def test_continue_refusals_are_409_in_words(client: TestClient) -> None:
    _ready(client)
    plan_id = client.post("/api/v1/plans", json={"mission": SIX}, headers=OPERATOR).json()[
        "plan_id"
    ]
    done = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR).json()
    assert _wait_end(client, done["run_id"])["state"] == "completed"
    r = _continue(client, done["run_id"])
    assert r.status_code == 409 and "completed" in r.json()["detail"]
    assert _report(client, done["run_id"])["continuation"]["possible"] is False

    # Nothing left: a run aborted after its only defect was captured.
    one = {**SIX, "name": "one", "waypoints": SIX["waypoints"][:2]}
    old = _faulted_mid_way(client, one)
    r = _continue(client, old)
    assert r.status_code == 409 and "nothing left to capture" in r.json()["detail"]

    # Another run active.
    stopped = _faulted_mid_way(client)
    busy = client.post("/api/v1/runs", json={"plan_id": plan_id}, headers=OPERATOR).json()
    r = _continue(client, stopped)
    assert r.status_code == 409 and "one run at a time" in r.json()["detail"]
    assert busy["run_id"] in r.json()["detail"]
    r = _continue(client, busy["run_id"])  # the active run itself
    assert r.status_code == 409 and "is still" in r.json()["detail"]
    assert _wait_end(client, busy["run_id"])["state"] == "completed"
    assert client.get(f"/api/v1/runs/{stopped}", headers=VIEWER).json()["continued_by"] is None

    assert _continue(client, "f" * 32).status_code == 404
    assert _continue(client, stopped, use_run_copy="yes").status_code == 422
    viewer = client.post(f"/api/v1/runs/{stopped}/continue", headers=VIEWER)
    assert viewer.status_code == 403


def test_a_changed_mission_file_is_refused_naming_its_version_unless_the_copy_is_asked(
    client: TestClient,
) -> None:
    assert client.post("/api/v1/missions", json=SIX, headers=OPERATOR).status_code == 201
    _ready(client)
    plan = client.post("/api/v1/plans", json={"mission_name": "six"}, headers=OPERATOR)
    run_id = client.post(
        "/api/v1/runs", json={"plan_id": plan.json()["plan_id"]}, headers=OPERATOR
    ).json()["run_id"]
    deadline = time.monotonic() + 30
    while _captures(client, run_id) < 1:
        assert time.monotonic() < deadline
        time.sleep(0.002)
    client.post(f"/api/v1/runs/{run_id}/abort", headers=OPERATOR)
    assert _wait_end(client, run_id)["state"] == "aborted"
    deadline = time.monotonic() + 10
    while client.get(f"/api/v1/runs/{run_id}", headers=VIEWER).json()["stopping"]:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    _ready(client)
    stored = client.get("/api/v1/missions/six", headers=VIEWER).json()
    changed = {**SIX, "profile": {"kind": "trapezoid", "v_max_mm_s": 150, "a_max_mm_s2": 300}}
    put = client.put(
        "/api/v1/missions/six",
        json=changed,
        headers={**OPERATOR, "If-Match": stored["version"]},
    )
    assert put.status_code == 200, put.json()
    r = _continue(client, run_id)
    assert r.status_code == 409, r.json()
    assert put.json()["version"] in r.json()["detail"] and "use_run_copy" in r.json()["detail"]
    assert client.get(f"/api/v1/runs/{run_id}", headers=VIEWER).json()["continued_by"] is None
    r = _continue(client, run_id, use_run_copy=True)
    assert r.status_code == 202, r.json()
    assert _wait_end(client, r.json()["run_id"])["state"] == "completed"


def test_a_blurred_picture_is_left_to_capture_and_a_sharp_or_pending_one_is_not() -> None:
    from app.runs.continuation import left_to_capture

    def defect(status: str, sharp: bool | None) -> dict[str, object]:
        capture = {"sharp": sharp, "url": "/x"}
        return {"status": status, "capture": capture}

    assert left_to_capture(defect("captured", False))  # blurred: take it again
    assert not left_to_capture(defect("captured", True))
    assert not left_to_capture(defect("captured", None))  # still rendering: not judged yet
    assert left_to_capture(defect("missed", True))
    assert left_to_capture({"status": "missed", "capture": None})
    assert not left_to_capture({"status": "captured", "capture": None})


def test_a_run_of_the_file_in_a_closed_fastest_order_is_the_same_mission_as_the_file() -> None:
    from app.runs.continuation import _same_defects
    from cdpr_core import Mission
    from cdpr_core.routing import reordered_mission

    file = Mission.model_validate(SIX)
    closed = reordered_mission(file, [0, 3, 1, 5, 2, 4, 6, 0])
    assert closed.waypoints[-1] == closed.waypoints[0]
    assert _same_defects(file, closed) and _same_defects(closed, file)
    one_less = Mission.model_validate({**SIX, "waypoints": SIX["waypoints"][:-1]})
    assert not _same_defects(one_less, closed)


def test_every_answer_about_a_run_carries_its_links(client: TestClient) -> None:
    stopped = _faulted_mid_way(client)
    r = _continue(client, stopped)
    assert r.status_code == 202 and r.json()["continues"] == stopped
    new = r.json()["run_id"]
    paused = client.post(f"/api/v1/runs/{new}/pause", headers=OPERATOR)
    if paused.status_code == 200:  # else it ended first on a fast machine
        assert paused.json()["continues"] == stopped
        aborted = client.post(f"/api/v1/runs/{new}/abort", headers=OPERATOR)
        assert aborted.status_code == 200 and aborted.json()["continues"] == stopped
    assert client.get(f"/api/v1/runs/{new}", headers=VIEWER).json()["continues"] == stopped
