"""Killing the console mid-run (and mid-save), restarting it, and the emergency stop under load.

Shared by ``test_crash_restart.py`` (a bounded number of iterations, asserting) and
``bench/crash_loop.py`` (more iterations, printing docs/crash_restart.md's figures).

A crash iteration: start the real console (``console.running_console``), enable, home,
plan and dispatch ``GRID`` (eleven defects around the home pose, a 0.1 s dwell and a
capture event at each, one every 0.93 s), let a client hammer mission saves (POST new names,
PUT existing ones), wait a seeded random time, read the run's events and telemetry over
REST, then SIGKILL the process. Before the restart: the run database as the dead process
left it (a copy of its files) passes ``PRAGMA integrity_check``, and every mission file
parses and holds either the last acknowledged save or the one in flight, never a mix.
After the restart: the run is interrupted, and its events and telemetry begin with exactly
what REST returned before the kill, followed by the interrupted event and nothing else.
"""

from __future__ import annotations

import json
import math
import random
import shutil
import sqlite3
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import httpx

from cdpr_core import Mission, MissionFileError, RobotConfig

from .console import Console, Workdir, ok, running_console, snapshot, start_run, wait_for

PAPER = json.loads(
    (Path(__file__).resolve().parents[2] / "missions/paper_example.json").read_text()
)
HAMMER_NAMES = tuple(f"hammer-{k}" for k in range(4))
HAMMER_MAX_SAVES = 100_000
HAMMER_MAX_S = 120.0
KILL_DELAY_S = (0.05, 4.0)


def _grid() -> dict[str, Any]:
    waypoints: list[dict[str, Any]] = [{"x_mm": 1000, "y_mm": 1000, "label": "start"}]
    for j, y in enumerate((1000, 1100, 1200)):
        row = (1000, 1100, 1200, 1300) if j % 2 == 0 else (1300, 1200, 1100, 1000)
        for x in row:
            if (x, y) != (1000, 1000):
                label = f"tube {len(waypoints)}"
                waypoints.append({"x_mm": x, "y_mm": y, "dwell_s": 0.1, "label": label})
    return {
        "name": "crash_grid",
        "waypoints": waypoints,
        # 500 mm/s^2 on the platform keeps the cables within the 540 mm/s^2 that plans
        # may use (the winch's 600 less its servo headroom).
        "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 500},
    }


GRID = _grid()  # 11.0 s from the home pose, no approach leg


# --- mission saves under fire ------------------------------------------------------------


def hammer_mission(name: str, rng: random.Random) -> dict[str, Any]:
    """A valid mission of 1 to 3000 waypoints (up to ~150 kB, so that a write takes a while)."""
    n = rng.randint(1, 3000)
    waypoints = [
        {"x_mm": round(rng.uniform(200, 1800), 3), "y_mm": round(rng.uniform(300, 1300), 3)}
        for _ in range(n)
    ]
    return {
        "name": name,
        "waypoints": waypoints,
        "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
    }


class MissionHammer:
    """One client saving missions as fast as it can; remembers, per name, the last save the
    console acknowledged and the one in flight, across kills and restarts."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.acked: dict[str, dict[str, Any] | None] = dict.fromkeys(HAMMER_NAMES)
        self.in_flight: tuple[str, dict[str, Any]] | None = None
        self.saves = 0
        self.refused: Counter[int] = Counter()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, console: Console) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, args=(console,), daemon=True)
        self._thread.start()

    def stop(self) -> tuple[str, dict[str, Any]] | None:
        """Stop and join the thread; the save that was in flight when it stopped, if any."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=30)
            if self._thread.is_alive():
                raise RuntimeError("the mission hammer did not stop within 30 s")
        return self.in_flight

    def _run(self, console: Console) -> None:
        deadline = time.monotonic() + HAMMER_MAX_S
        with console.client(timeout_s=10.0) as client:
            for _ in range(HAMMER_MAX_SAVES):
                if self._stop.is_set() or time.monotonic() > deadline:
                    return
                name = self.rng.choice(HAMMER_NAMES)
                body = hammer_mission(name, self.rng)
                self.in_flight = (name, body)
                try:
                    if self.acked[name] is None:
                        response = client.post("/missions", json=body)
                    else:
                        response = client.put(
                            f"/missions/{name}", json=body, headers={"If-Match": "*"}
                        )
                except httpx.TransportError:
                    return  # the console was killed: this save stays in flight
                if response.status_code in (200, 201):
                    self.acked[name] = body
                    self.saves += 1
                else:
                    self.refused[response.status_code] += 1
                self.in_flight = None

    def reconcile(self, on_disk: dict[str, Mission | None]) -> None:
        """After a kill: what is on disk is now the last acknowledged state."""
        for name in HAMMER_NAMES:
            mission = on_disk.get(name)
            self.acked[name] = None if mission is None else json.loads(mission.to_json())
        self.in_flight = None


@dataclass
class MissionCheck:
    """The missions folder after a kill."""

    files: int = 0
    unparsable: list[str] = field(default_factory=list)
    unexpected: list[str] = field(default_factory=list)  # parses, but is neither save
    temp_files: int = 0  # the store's '.<name>.json.*.tmp', left by a kill mid-write
    in_flight_landed: bool | None = None  # the in-flight save is the one on disk

    @property
    def ok(self) -> bool:
        return not self.unparsable and not self.unexpected


def check_missions(
    work: Workdir, hammer: MissionHammer, in_flight: tuple[str, dict[str, Any]] | None
) -> MissionCheck:
    out = MissionCheck()
    on_disk: dict[str, Mission | None] = dict.fromkeys(HAMMER_NAMES)
    for path in sorted(work.missions.glob("*.json")):
        out.files += 1
        try:
            if path.name == "robot.json":
                RobotConfig.load(path)
                continue
            mission = Mission.load(path)
        except (MissionFileError, ValueError) as exc:
            out.unparsable.append(f"{path.name}: {exc}")
            continue
        if path.stem in on_disk:
            on_disk[path.stem] = mission
        elif path.stem not in ("paper_example", GRID["name"]):
            out.unexpected.append(path.name)
    out.temp_files = len(list(work.missions.glob(".*.tmp")))
    for name in HAMMER_NAMES:
        allowed = [hammer.acked[name]]
        if in_flight is not None and in_flight[0] == name:
            allowed.append(in_flight[1])
        found = on_disk[name]
        expected = [None if a is None else Mission.model_validate(a) for a in allowed]
        if found not in expected:
            out.unexpected.append(f"{name}.json holds neither the acknowledged nor the new save")
        if in_flight is not None and in_flight[0] == name:
            out.in_flight_landed = found == expected[-1] and expected[0] != expected[-1]
    hammer.reconcile(on_disk)
    return out


# --- the run database ----------------------------------------------------------------------


def integrity_of_copy(database: Path, scratch: Path) -> tuple[str, sqlite3.Row | None, int]:
    """``PRAGMA integrity_check`` of a copy of the database files as they are (the WAL and
    its index too), so the console's own restart still finds what the dead process left.
    Also the last run's row and the number of events."""
    if scratch.exists():
        shutil.rmtree(scratch)
    scratch.mkdir(parents=True)
    for suffix in ("", "-wal", "-shm"):
        source = database.with_name(database.name + suffix)
        if source.exists():
            shutil.copy2(source, scratch / source.name)
    db = sqlite3.connect(scratch / database.name)
    try:
        db.row_factory = sqlite3.Row
        result = db.execute("PRAGMA integrity_check").fetchone()[0]
        row = db.execute("SELECT * FROM runs ORDER BY rowid DESC LIMIT 1").fetchone()
        events = (
            0
            if row is None
            else db.execute(
                "SELECT COUNT(*) FROM run_events WHERE run_id = ?", (row["run_id"],)
            ).fetchone()[0]
        )
    finally:
        db.close()
    return str(result), row, int(events)


def integrity_live(database: Path) -> str:
    """``PRAGMA integrity_check`` of the live database, read beside the running console."""
    db = sqlite3.connect(f"file:{database}?mode=ro", uri=True)
    try:
        return str(db.execute("PRAGMA integrity_check").fetchone()[0])
    finally:
        db.close()


# --- one kill, and what the restart finds --------------------------------------------------


@dataclass
class KillRecord:
    iteration: int
    delay_s: float
    run_id: str
    state_before: str
    events_before: list[dict[str, Any]]
    telemetry_before: list[dict[str, Any]]
    save_in_flight: bool
    returncode: int
    integrity: str = ""
    raw_state: str = ""
    raw_events: int = 0
    missions: MissionCheck = field(default_factory=MissionCheck)
    restart_s: float = 0.0
    state_after: str = ""
    reason_after: str = ""
    events_after: int = 0
    events_prefix_ok: bool = False
    only_interrupted_added: bool = False
    telemetry_after: int = 0
    telemetry_prefix_ok: bool = False
    integrity_after: str = ""
    missions_listed_ok: bool = False

    @property
    def ok(self) -> bool:
        return (
            self.returncode == -9
            and self.integrity == "ok"
            and self.integrity_after == "ok"
            and self.raw_state in ("queued", "running")
            and self.state_after == "interrupted"
            and self.events_prefix_ok
            and self.only_interrupted_added
            and self.events_after == self.raw_events + 1
            and self.telemetry_prefix_ok
            and self.missions.ok
            and self.missions_listed_ok
        )


def _kill_during_run(
    console: Console, rng: random.Random, hammer: MissionHammer, iteration: int
) -> KillRecord:
    with console.client() as client:
        run_id = start_run(client, GRID["name"])
        wait_for(
            "the run to be running",
            lambda: ok(client.get(f"/runs/{run_id}"))["state"] == "running",
            timeout_s=20.0,
        )
        hammer.start(console)
        delay = rng.uniform(*KILL_DELAY_S)
        time.sleep(delay)
        info = ok(client.get(f"/runs/{run_id}"))
        events = ok(client.get(f"/runs/{run_id}/events"))["events"]
        telemetry = ok(client.get(f"/runs/{run_id}/telemetry"))["samples"]
        save_in_flight = hammer.in_flight is not None
        returncode = console.kill()
    return KillRecord(
        iteration=iteration,
        delay_s=delay,
        run_id=run_id,
        state_before=info["state"],
        events_before=events,
        telemetry_before=telemetry,
        save_in_flight=save_in_flight,
        returncode=returncode,
    )


def _after_restart(console: Console, work: Workdir, record: KillRecord) -> None:
    with console.client() as client:
        info = ok(client.get(f"/runs/{record.run_id}"))
        events = ok(client.get(f"/runs/{record.run_id}/events"))["events"]
        telemetry = ok(client.get(f"/runs/{record.run_id}/telemetry"))["samples"]
        listed = ok(client.get("/missions"))["missions"]
    record.state_after = info["state"]
    record.reason_after = info["reason"] or ""
    record.events_after = len(events)
    n = len(record.events_before)
    record.events_prefix_ok = events[:n] == record.events_before
    added = events[record.raw_events :]
    record.only_interrupted_added = (
        len(added) == 1
        and added[0]["kind"] == "state"
        and added[0]["data"].get("state") == "interrupted"
        and added[0]["message"] == record.reason_after
    )
    record.telemetry_after = len(telemetry)
    record.telemetry_prefix_ok = telemetry[: len(record.telemetry_before)] == (
        record.telemetry_before
    )
    record.integrity_after = integrity_live(work.database)
    record.missions_listed_ok = all(m["error"] is None for m in listed)


def crash_loop(work: Workdir, iterations: int, seed: int) -> list[KillRecord]:
    """``iterations`` kills, each followed by a restart that checks it (see the module
    docstring)."""
    rng = random.Random(seed)
    hammer = MissionHammer(seed + 1)
    (work.missions / f"{GRID['name']}.json").write_text(json.dumps(GRID, indent=2) + "\n")
    records: list[KillRecord] = []
    pending: KillRecord | None = None
    for i in range(iterations + 1):
        started = time.monotonic()
        with running_console(work) as console:
            restart_s = time.monotonic() - started
            if pending is not None:
                pending.restart_s = restart_s
                _after_restart(console, work, pending)
                records.append(pending)
                pending = None
            if i == iterations:
                break
            try:
                record = _kill_during_run(console, rng, hammer, i)
            finally:
                in_flight = hammer.stop()
        record.integrity, row, record.raw_events = integrity_of_copy(
            work.database, work.root / "copy"
        )
        record.raw_state = "" if row is None else str(row["state"])
        record.missions = check_missions(work, hammer, in_flight)
        pending = record
    return records


# --- the emergency stop under load ----------------------------------------------------------


@dataclass
class LoadStats:
    requests: Counter[str] = field(default_factory=Counter)
    latencies_s: list[float] = field(default_factory=list)
    statuses: Counter[int] = field(default_factory=Counter)
    transport_errors: int = 0

    @property
    def server_errors(self) -> int:
        return sum(n for code, n in self.statuses.items() if code >= 500)


def _jittered_paper(rng: random.Random) -> dict[str, Any]:
    """The paper's mission with every waypoint moved a little, so every plan is new work."""
    mission = json.loads(json.dumps(PAPER))
    mission["name"] = f"load-{rng.randrange(10**9)}"
    for wp in mission["waypoints"]:
        wp["x_mm"] += round(rng.uniform(-20, 20), 2)
        wp["y_mm"] += round(rng.uniform(-20, 20), 2)
    return mission


# What a loading client asks for, drawn uniformly: reads of every kind, and plans (twice as
# often: planning is the CPU-heavy request).
LOAD_MIX = ("drive", "runs", "run", "events", "telemetry", "missions", "plan", "plan")


def _load_client(
    console: Console, run_id: str, seed: int, stop: threading.Event, stats: LoadStats,
    lock: threading.Lock, max_s: float, mix: tuple[str, ...],
) -> None:  # fmt: skip
    rng = random.Random(seed)
    deadline = time.monotonic() + max_s
    kinds = list(mix)
    with console.client(token="reliability-operator", timeout_s=30.0) as client:
        for _ in range(100_000):
            if stop.is_set() or time.monotonic() > deadline:
                return
            kind = rng.choice(kinds)
            started = time.monotonic()
            try:
                if kind == "drive":
                    response = client.get("/drive")
                elif kind == "runs":
                    response = client.get("/runs")
                elif kind == "run":
                    response = client.get(f"/runs/{run_id}")
                elif kind == "events":
                    response = client.get(f"/runs/{run_id}/events")
                elif kind == "telemetry":
                    response = client.get(f"/runs/{run_id}/telemetry")
                elif kind == "missions":
                    response = client.get("/missions")
                else:
                    response = client.post("/plans", json={"mission": _jittered_paper(rng)})
            except httpx.TransportError:
                with lock:
                    stats.transport_errors += 1
                continue
            with lock:
                stats.requests[kind] += 1
                stats.latencies_s.append(time.monotonic() - started)
                stats.statuses[response.status_code] += 1


def _parse_at(text: str) -> float:
    return datetime.fromisoformat(text).timestamp()


@dataclass
class EstopRecord:
    clients: int
    load_s: float  # how long the load ran before the stop
    response_s: float  # the estop request until its 202, at the client
    aborted_s: float  # until the server recorded the run aborted ('at' of the event)
    rest_s: float  # until the server recorded the drive at rest and disabled
    observed_s: float  # until a client polling under load saw it (GET /runs, GET /drive)
    drive_lag_s: float  # how far the simulated drive's clock ran behind the wall at the stop
    max_tick_lag_s: float  # the dispatcher's worst tick behind its slot, since the start
    underrun_cycles: int  # cycles the drive ran on a dry setpoint buffer, since the start
    speed_mm_s: float  # at the stop, from the stopping distance the drive announced
    stopping_mm: float
    decel_mm_s2: float
    run_reason: str
    drive_state: str
    load: LoadStats

    @property
    def ramp_s(self) -> float:
        """The time the deceleration itself takes, v / a."""
        return self.speed_mm_s / self.decel_mm_s2

    @property
    def overhead_s(self) -> float:
        return self.rest_s - self.ramp_s


def estop_under_load(
    console: Console, clients: int, seed: int, load_before_s: float = 1.5,
    cruise_after_s: float = 2.5, max_wait_s: float = 20.0, mix: tuple[str, ...] = LOAD_MIX,
) -> EstopRecord:  # fmt: skip
    """Dispatch the paper's mission, load the API with ``clients`` threads (reads and plans)
    and, with the platform cruising on the approach leg, POST /estop; measure."""
    stats, lock, stop = LoadStats(), threading.Lock(), threading.Event()
    threads: list[threading.Thread] = []
    with console.client() as client:
        run_id = start_run(client)
        wait_for(
            "the run to be running",
            lambda: ok(client.get(f"/runs/{run_id}"))["state"] == "running",
            timeout_s=20.0,
        )
        running_at = time.monotonic()
        try:
            for k in range(clients):
                thread = threading.Thread(
                    target=_load_client,
                    args=(console, run_id, seed * 1000 + k, stop, stats, lock, 60.0, mix),
                    daemon=True,
                )
                thread.start()
                threads.append(thread)
            load_started = time.monotonic()
            # Cruising (200 mm/s from 2.1 s to 4.3 s of the approach), under load for a while.
            time.sleep(max(load_before_s, cruise_after_s - (load_started - running_at)))
            with console.client(token="reliability-viewer") as estop_client:
                t_request = time.time()
                response = estop_client.post("/estop")
                t_response = time.time()
            ok(response, 202)
            load_s = time.monotonic() - load_started

            def stopped() -> dict[str, Any] | None:
                run = ok(client.get(f"/runs/{run_id}"))
                drive = ok(client.get("/drive"))
                done = run["state"] == "aborted" and drive["at_rest"]
                done = done and drive["state"] == "switch_on_disabled"
                return {"run": run, "drive": drive} if done else None

            seen = wait_for("the drive at rest and disabled", stopped, timeout_s=max_wait_s)
            t_seen = time.time()
        finally:
            stop.set()
            for thread in threads:
                thread.join(timeout=60)
        events = ok(client.get(f"/runs/{run_id}/events"))["events"]
    cadence = snapshot(console)["cadence"]
    aborted = next(
        e for e in events if e["kind"] == "state" and e["data"].get("state") == "aborted"
    )
    ramp = next(
        e for e in events if e["message"].startswith("quick stop: emergency stop; decelerating")
    )
    disabled = next(e for e in events if e["message"] == "at rest: drive disabled")
    distance = float(ramp["data"]["stopping_distance_mm"])
    decel = float(seen["drive"]["quick_stop_decel_mm_s2"])
    return EstopRecord(
        clients=clients,
        load_s=load_s,
        response_s=t_response - t_request,
        aborted_s=_parse_at(aborted["at"]) - t_request,
        rest_s=_parse_at(disabled["at"]) - t_request,
        observed_s=t_seen - t_request,
        drive_lag_s=(_parse_at(aborted["at"]) - _parse_at(seen["run"]["started_at"]))
        - float(aborted["t_s"]),
        max_tick_lag_s=float(cadence["max_tick_lag_s"]),
        underrun_cycles=int(cadence["buffer_underrun_cycles"]),
        speed_mm_s=math.sqrt(2 * decel * distance),
        stopping_mm=distance,
        decel_mm_s2=decel,
        run_reason=seen["run"]["reason"],
        drive_state=seen["drive"]["state"],
        load=stats,
    )
