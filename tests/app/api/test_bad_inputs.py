"""docs/bad_inputs.md, row by row: each bad input gets a clear 4xx or a clear error, and
nothing stored before is damaged.

One console (module-scoped) holds two stored missions and a completed run before any bad
request is sent; every request here is made inside ``unchanged()``, which compares the
mission folder's files byte for byte and the run and idempotency databases row by row
before and after. The ``CASES`` ids are the catalogue's row ids (test_the_catalogue_...
checks that every row of docs/bad_inputs.md has its test).
"""

from __future__ import annotations

import json
import re
import shutil
import sqlite3
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from hypothesis import example, given
from hypothesis import strategies as st

from app.api.schemas import MISSION_NAME_PATTERN
from app.main import build_services, create_app
from app.missions.store import RESERVED, MissionNameError, validate_mission_name
from app.settings import Settings
from cdpr_core import MissionFileError

from .conftest import OPERATOR, ROOT, VIEWER

PAPER: dict[str, Any] = json.loads((ROOT / "missions" / "paper_example.json").read_text())
ROBOT: dict[str, Any] = json.loads((ROOT / "missions" / "robot.json").read_text())
JSON_HEADERS = {**OPERATOR, "Content-Type": "application/json"}
CATALOGUE = ROOT / "docs" / "bad_inputs.md"


def mission(**changes: Any) -> dict[str, Any]:
    return {**PAPER, **changes}


def waypoint_raw(value: str) -> bytes:
    """The paper's mission with its first x_mm written as ``value``, verbatim."""
    text = json.dumps({"mission": PAPER})
    return text.replace('"x_mm": 200', f'"x_mm": {value}', 1).encode()


@dataclass
class Console:
    client: TestClient
    settings: Settings
    run_id: str


def _state(settings: Settings) -> dict[str, Any]:
    """Everything stored: each file of the mission folder, each row of each database."""
    state: dict[str, Any] = {
        p.name: p.read_bytes() for p in sorted(settings.missions_dir.iterdir()) if p.is_file()
    }
    for db in sorted(settings.data_dir.glob("*.sqlite3")):
        with sqlite3.connect(db) as connection:
            state[db.name] = list(connection.iterdump())
        connection.close()
    return state


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Console]:
    folder = tmp_path_factory.mktemp("console")
    missions = folder / "missions"
    missions.mkdir()
    for name in ("robot.json", "paper_example.json"):
        shutil.copy(ROOT / "missions" / name, missions / name)
    settings = Settings(
        data_dir=folder / "data",
        missions_dir=missions,
        api_tokens={"op-token": "operator", "view-token": "viewer"},
        clock="simulated",
        enable_scene=False,
    )
    with TestClient(create_app(settings)) as client:
        short = {
            "name": "short",
            "waypoints": [{"x_mm": 1000, "y_mm": 1000}, {"x_mm": 1200, "y_mm": 900}],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
        }
        assert client.post("/api/v1/missions", json=short, headers=OPERATOR).status_code == 201
        for action in ("enable", "home"):
            assert client.post(f"/api/v1/drive/{action}", headers=OPERATOR).status_code == 200
        plan = client.post("/api/v1/plans", json={"mission_name": "short"}, headers=OPERATOR)
        run = client.post(
            "/api/v1/runs",
            json={"plan_id": plan.json()["plan_id"]},
            headers={**OPERATOR, "Idempotency-Key": "first-run"},
        )
        run_id = run.json()["run_id"]
        deadline = time.monotonic() + 30
        while client.get(f"/api/v1/runs/{run_id}", headers=VIEWER).json()["state"] != "completed":
            assert time.monotonic() < deadline, "the first run did not complete"
            time.sleep(0.02)
        yield Console(client, settings, run_id)


@contextmanager
def unchanged(console: Console) -> Iterator[None]:
    before = _state(console.settings)
    assert "runs.sqlite3" in before and "short.json" in before  # there is something to damage
    yield
    after = _state(console.settings)
    assert after.keys() == before.keys(), "files appeared or went"
    for name in before:
        assert after[name] == before[name], f"{name} changed"


@dataclass(frozen=True)
class Case:
    """One row of the catalogue: a request, the status it gets, words the answer has."""

    method: str
    path: str
    status: int
    says: str  # a regex the problem's detail (or its fields) must match
    json: Any = None
    content: bytes | None = None
    headers: dict[str, str] = field(default_factory=lambda: dict(OPERATOR))


def body(raw: bytes, content_type: str | None = "application/json") -> dict[str, Any]:
    headers = dict(OPERATOR)
    if content_type is not None:
        headers["Content-Type"] = content_type
    return {"content": raw, "headers": headers}


MANY = [{"x_mm": 200 + i % 1600, "y_mm": 700 + i % 600} for i in range(10_001)]
DWELLING = [{"x_mm": 200 + i % 1600, "y_mm": 1000, "dwell_s": 1.0} for i in range(10_000)]
HUGE = [{"x_mm": 1000.125, "y_mm": 1000.125, "label": "tube"} for _ in range(60_000)]
NESTED = b'{"mission": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
PLAN = "/api/v1/plans"
MISSIONS = "/api/v1/missions"
CASES: dict[str, Case] = {
    # Numbers
    "N1": Case("POST", PLAN, 422, r"waypoints\.0\.x_mm: must be a finite number",
               **body(waypoint_raw("NaN"))),
    "N2": Case("POST", PLAN, 422, r"waypoints\.0\.x_mm: must be a finite number",
               **body(waypoint_raw("Infinity"))),
    "N3": Case("POST", PLAN, 422, r"profile\.v_max_mm_s: must be a finite number",
               **body(json.dumps({"mission": PAPER}).replace('"v_max_mm_s": 200',
                                                             '"v_max_mm_s": -Infinity').encode())),
    "N4": Case("POST", PLAN, 422, r"waypoints\.0\.x_mm: must be a finite number",
               **body(waypoint_raw("1e400"))),
    "N5": Case("POST", PLAN, 422, r"waypoints\.0\.x_mm: Input should be a valid number",
               **body(waypoint_raw('"200"'))),
    "N6": Case("POST", PLAN, 422, r"waypoints\.0\.x_mm: Input should be a valid number",
               **body(waypoint_raw('"NaN"'))),
    "N7": Case("POST", PLAN, 422, r"waypoints\.0\.x_mm: Input should be a valid number",
               **body(waypoint_raw("true"))),
    "N8": Case("POST", PLAN, 422, r"waypoints\.0\.x_mm: Input should be less than or equal "
               r"to 1000000", json={"mission": mission(waypoints=[{"x_mm": 1e308, "y_mm": 1}])}),
    "N12": Case("POST", PLAN, 422, r"Mission is infeasible.*999999.0 mm outside the frame",
                json={"mission": mission(waypoints=[{"x_mm": -999_999, "y_mm": 999_999}])}),
    "N9": Case("GET", "/api/v1/runs?limit=1e3", 422, r"limit: Input should be a valid integer"),
    "N10": Case("GET", "/api/v1/plans/x/samples?rate_hz=NaN", 422,
                r"rate_hz: must be a finite number"),
    "N11": Case("POST", PLAN, 422, r"waypoints\.0\.x_mm: Input should be a valid number",
                json={"mission": mission(waypoints=[{"x_mm": None, "y_mm": 1}])}),
    # Sizes
    "S1": Case("POST", PLAN, 422, r"waypoints: List should have at most 10000 items",
               json={"mission": mission(waypoints=MANY)}),
    "S2": Case("POST", PLAN, 422, r"waypoints: the mission would need .* samples.*"
               r"shorten the dwells", json={"mission": mission(waypoints=DWELLING)}),
    "S3": Case("POST", PLAN, 413, r"request bodies are limited to 2000000 bytes",
               json={"mission": mission(waypoints=HUGE)}),
    "S5": Case("POST", PLAN, 400, r"cannot be read as JSON.*nested too deeply", **body(NESTED)),
    "S6": Case("POST", MISSIONS, 422, r"name: .*at most 64 characters",
               json=mission(name="m" * 150)),
    # Content types and encodings
    "T1": Case("POST", PLAN, 415, r"application/json .*text/plain",
               **body(b'{"mission_name": "short"}', "text/plain")),
    "T2": Case("POST", PLAN, 415, r"application/x-www-form-urlencoded",
               **body(b"mission_name=short", "application/x-www-form-urlencoded")),
    "T3": Case("POST", PLAN, 415, r"no Content-Type", **body(b'{"mission_name": "short"}', None)),
    "T4": Case("POST", PLAN, 400, r"not UTF-8",
               **body('{"mission_name": "caf\u00e9"}'.encode("latin-1"))),
    "T5": Case("POST", PLAN, 422, r"body: Input should be a valid dictionary",
               **body(b'["mission_name", "short"]')),
    "T6": Case("POST", PLAN, 422, r"body: not JSON at character 17: Unterminated string",
               **body(b'{"mission_name": "sho')),
    # Names: path traversal, reserved, unicode
    "P1": Case("GET", f"{MISSIONS}/..%2F..%2Fetc%2Fpasswd", 404, r"Not Found"),
    "P2": Case("POST", MISSIONS, 422, r"name: mission names are", json=mission(name="../../x")),
    "P3": Case("DELETE", f"{MISSIONS}/%2E%2E", 422, r"name: mission names are",
               headers={**OPERATOR, "If-Match": "*"}),
    "P4": Case("PUT", f"{MISSIONS}/robot", 422, r"'robot' is reserved",
               json=mission(name="robot"), headers={**OPERATOR, "If-Match": "*"}),
    "P5": Case("GET", f"{MISSIONS}/a%5Cb", 422, r"name: mission names are"),
    "P6": Case("GET", f"{MISSIONS}/short%00.json", 422, r"name: mission names are"),
    "P7": Case("POST", MISSIONS, 422, r"name: mission names are", json=mission(name="caf\u00e9")),
    "P8": Case("POST", MISSIONS, 422, r"name: mission names are",
               json=mission(name="\u202enosj.exe")),
    "P9": Case("GET", f"{MISSIONS}/%EF%BC%8E%EF%BC%8E", 422, r"name: mission names are"),
    "P10": Case("GET", f"{MISSIONS}/{'a' * 65}", 422, r"name: String should have at most 64"),
    "P11": Case("PUT", f"{MISSIONS}/short", 409, r"body's name 'paper_example' differs",
                json=mission(), headers={**OPERATOR, "If-Match": "*"}),
    "P12": Case("POST", MISSIONS, 422, r"name: mission names are", json=mission(name="short.")),
    # Other refusals
    "O1": Case("POST", PLAN, 422, r"Mission is infeasible",
               json={"mission": mission(waypoints=[{"x_mm": 0, "y_mm": 0}])}),
    "O2": Case("POST", PLAN, 422, r"profile: segment 0 would never end",
               json={"mission": mission(profile={"kind": "equal_thirds", "v_max_mm_s": 1e-300,
                                                 "a_max_mm_s2": 1})}),
    "O3": Case("PUT", f"{MISSIONS}/short", 412, r"changed since version",
               json={**mission(name="short")}, headers={**OPERATOR, "If-Match": '"garbage"'}),
    "O4": Case("DELETE", f"{MISSIONS}/short", 428, r"send the mission's current version"),
    "O5": Case("POST", "/api/v1/runs", 422, r"an Idempotency-Key is 1 to 200 characters",
               json={"plan_id": "x"}, headers={**OPERATOR, "Idempotency-Key": "a\tb"}),
    "O6": Case("POST", PLAN, 404, r"no mission named 'short-not'",
               **body(b'{"mission_name": "short", "mission_name": "short-not"}')),
}  # fmt: skip


def _problem(response: Any) -> str:
    try:
        problem = response.json()
    except ValueError:
        return response.text
    return json.dumps(problem)


@pytest.mark.parametrize("row", list(CASES))
def test_each_bad_request_gets_a_clear_4xx_and_damages_nothing(console: Console, row: str) -> None:
    case = CASES[row]
    with unchanged(console):
        response = console.client.request(
            case.method, case.path, json=case.json, content=case.content, headers=case.headers
        )
    assert response.status_code == case.status, (row, response.status_code, response.text[:500])
    assert response.headers["content-type"] == "application/problem+json"
    assert re.search(case.says, _problem(response)), (row, response.text[:500])


def test_s4_a_streamed_body_over_the_limit_is_cut_off(console: Console) -> None:
    def chunks() -> Iterator[bytes]:  # no Content-Length: the limit counts as it reads
        yield b'{"mission": {"name": "x", "waypoints": ['
        for _ in range(3000):
            yield b'{"x_mm": 1000, "y_mm": 1000, "label": "' + b"a" * 900 + b'"},'
        yield b"]}}"

    with unchanged(console):
        response = console.client.post(PLAN, content=chunks(), headers=JSON_HEADERS)
    assert response.status_code == 413 and "limited to" in response.json()["detail"]


def test_o1_a_waypoint_on_an_anchor_is_answered_with_null_for_what_is_not_a_number(
    console: Console,
) -> None:
    with unchanged(console):
        response = console.client.post(
            PLAN, json={"mission": mission(waypoints=[{"x_mm": 0, "y_mm": 0}])}, headers=OPERATOR
        )
    violations = response.json()["violations"]
    assert response.status_code == 422 and any(v["value"] is None for v in violations)
    assert any("margin" in v["message"] for v in violations)  # the cause, in words


def _place(console: Console, name: str, raw: bytes) -> Callable[[], None]:
    path = console.settings.missions_dir / name
    path.write_bytes(raw)
    return lambda: path.unlink()


@pytest.mark.parametrize(
    ("row", "raw", "says"),
    [
        ("F1", (ROOT / "missions" / "paper_example.json").read_bytes()[:150], "Invalid JSON"),
        ("F2", json.dumps(mission(schema_version=3)).encode(), "update the console to open it"),
        ("F3", json.dumps(mission(waypoints="along the tubes")).encode(), "waypoints: "),
    ],
)
def test_a_damaged_mission_file_in_the_folder_is_listed_with_its_fault(
    console: Console, row: str, raw: bytes, says: str
) -> None:
    remove = _place(console, "damaged.json", raw)
    try:
        with unchanged(console):
            listing = console.client.get(MISSIONS, headers=VIEWER).json()["missions"]
            one = console.client.get(f"{MISSIONS}/damaged", headers=VIEWER)
            plan = console.client.post(PLAN, json={"mission_name": "damaged"}, headers=OPERATOR)
    finally:
        remove()
    damaged = next(m for m in listing if m["name"] == "damaged")
    assert damaged["mission"] is None and says in damaged["error"], row
    assert {m["name"] for m in listing} >= {"paper_example", "short"}  # the rest still listed
    assert one.status_code == 200 and one.json()["mission"] is None and says in one.json()["error"]
    assert plan.status_code == 422 and "mission 'damaged' is not valid" in plan.json()["detail"]


def test_f4_a_file_whose_name_is_not_a_mission_name_is_not_listed(console: Console) -> None:
    remove = _place(
        console, "two words.json", (ROOT / "missions" / "paper_example.json").read_bytes()
    )
    try:
        with unchanged(console):
            names = {
                m["name"] for m in console.client.get(MISSIONS, headers=VIEWER).json()["missions"]
            }
    finally:
        remove()
    assert "two words" not in names and "short" in names


def _bad_robot_settings(tmp_path: Path, robot: dict[str, Any] | bytes) -> Settings:
    missions = tmp_path / "missions"
    missions.mkdir()
    raw = robot if isinstance(robot, bytes) else json.dumps(robot).encode()
    (missions / "robot.json").write_bytes(raw)
    return Settings(
        data_dir=tmp_path / "data",
        missions_dir=missions,
        api_tokens={"op-token": "operator"},
        clock="simulated",
        enable_scene=False,
    )


@pytest.mark.parametrize(
    ("row", "robot", "says"),
    [
        ("R1", {**ROBOT, "tension_min_n": 250.0}, r"robot\.json: .*tension_min_n \(250.0 N\)"),
        ("R1", {**ROBOT, "edge_margin_mm": 800.0}, r"robot\.json: .*edge_margin_mm \(800.0 mm\)"),
        ("R1", {**ROBOT, "home_x_mm": 5000.0}, r"robot\.json: .*home \(5000.0, 1000.0\) mm"),
        ("R1", {**ROBOT, "frame_width_mm": -1.0}, r"robot\.json: frame_width_mm: .*greater than 0"),
        ("R2", b'{"frame_width_mm": 2000', r"robot\.json: .*Invalid JSON"),
    ],
)
def test_the_console_refuses_to_start_on_an_impossible_robot_file(
    tmp_path: Path, row: str, robot: dict[str, Any] | bytes, says: str
) -> None:
    settings = _bad_robot_settings(tmp_path, robot)
    with pytest.raises(MissionFileError, match=says):
        build_services(settings)
    with pytest.raises(MissionFileError, match=says), TestClient(create_app(settings)):
        pass  # the lifespan fails: uvicorn prints the message and exits
    assert not settings.data_dir.exists(), "nothing is created before the robot file is read"


@given(st.text(max_size=70) | st.sampled_from([n.upper() for n in RESERVED]))
@example("PLANT")  # reserved in any case, as 'robot' is
def test_the_schema_pattern_is_the_stores_name_rule(name: str) -> None:
    try:
        validate_mission_name(name)
        valid = True
    except MissionNameError:
        valid = name.lower() in RESERVED  # reserved: well formed, but taken
    assert valid == bool(re.fullmatch(MISSION_NAME_PATTERN, name) and len(name) <= 64)


def test_the_catalogue_has_a_test_for_every_row() -> None:
    rows = re.findall(r"^\| ([A-Z]\d+) \|", CATALOGUE.read_text(), flags=re.M)
    assert len(rows) == len(set(rows)), "a row id is used twice"
    here = Path(__file__).read_text()
    files = (ROOT / "tests" / "core" / "test_bad_files.py").read_text()
    missing = [r for r in rows if not (r in CASES or f'"{r}"' in here or f"_{r.lower()}_" in here
                                       or f"{r}:" in files)]  # fmt: skip
    assert not missing, f"rows without a test: {missing}"
    assert set(CASES) <= set(rows), f"cases not in the catalogue: {set(CASES) - set(rows)}"
