"""GET /api/v1/findings over 100,000 stored findings: p50 and p95 of filtered pages.

Run: ``.venv/bin/python bench/bench_findings.py [N]``. Generates N findings (default
100,000; seed 1) as ten years of outages would leave them: 2,000 runs of 50 defects on the
default plant's two walls (3,000 and 2,000 places on tubes 1..157 and 1..117, EL 8..48 m,
seen again from outage to outage within a few mm), each with a kind, a severity and a
work order, written straight into a fresh findings database (ANALYZEd, as
the store does after a bulk load). Then asks the console (create_app, in-process HTTP
through the ASGI stack: validation, query, JSON) for pages of 50 with each filter below,
200 times each, and the store for the same query alone (SQL p95), and prints the table
docs/findings.md quotes.
"""

from __future__ import annotations

import os
import shutil
import statistics
import sys
import tempfile
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
from fastapi.testclient import TestClient

from app.api.findings import finding_filter
from app.findings.build import DATABASE
from app.findings.store import FindingFilter, FindingStore
from app.findings.vocabulary import KINDS, SEVERITIES
from app.main import create_app
from app.settings import Settings

ROOT = Path(__file__).resolve().parent.parent
REPEATS = 200
TOKEN = {"Authorization": "Bearer bench"}
QUERIES: dict[str, dict[str, Any]] = {
    "newest page, no filter": {},
    "wall + 10 tubes + 2 m of elevation": {
        "wall": "rear", "tube_min": 80, "tube_max": 89,
        "elevation_min_mm": 30000, "elevation_max_mm": 32000,
    },
    "one tube, whole wall height": {"wall": "rear", "tube_min": 87, "tube_max": 87},
    "kind + severity": {"kind": "crack", "severity": ["repair_now", "repair_next_outage"]},
    "date range (one year)": {"since": "2022-01-01", "until": "2022-12-31"},
    "work order": {"work_order": "WO-00001234"},
    "wall + severity + one year": {
        "wall": "left", "severity": "repair_now", "since": "2024-01-01", "until": "2024-12-31",
    },
    "wall map: latest per place, one wall": {"wall": "rear", "latest_per_place": "true"},
    "wall map, 20 tubes": {
        "wall": "rear", "tube_min": 60, "tube_max": 79, "latest_per_place": "true",
    },
    "page 20 (offset 950) of a wall": {"wall": "rear", "offset": 950},
}  # fmt: skip


PLACES = {"rear": (157, 3000), "left": (117, 2000)}  # tubes, places revisited per wall


def generate(n: int, seed: int = 1) -> list[dict[str, Any]]:
    """Findings at places that recur from outage to outage (a defect is seen again)."""
    rng = np.random.default_rng(seed)
    per_run = 50
    n_runs = -(-n // per_run)
    start = datetime(2017, 1, 1, tzinfo=UTC)
    run_days = np.sort(rng.uniform(0, 3650, n_runs))
    run_of = np.arange(n) // per_run
    walls = np.where(rng.random(n_runs) < 0.6, "rear", "left")[run_of]
    tubes = np.empty(n, dtype=np.int64)
    elevations = np.empty(n)
    for wall, (n_tubes, n_places) in PLACES.items():
        place_tube = rng.integers(1, n_tubes + 1, n_places)
        place_el = rng.uniform(8000, 48000, n_places)
        on = walls == wall
        pick = rng.integers(0, n_places, int(on.sum()))
        tubes[on] = place_tube[pick]
        elevations[on] = np.round(place_el[pick] + rng.normal(0, 3, pick.size), 1)
    kinds = np.asarray(KINDS)[rng.integers(0, len(KINDS), n)]
    severities = np.asarray(SEVERITIES)[rng.choice(4, n, p=[0.55, 0.3, 0.1, 0.05])]
    seconds = run_days[run_of] * 86_400 + (np.arange(n) % per_run) * 30
    out = []
    for i in range(n):  # rows for SQLite: one dict each (the bench's set-up, not timed)
        at = (start + timedelta(seconds=float(seconds[i]))).isoformat(timespec="milliseconds")
        run = int(run_of[i])
        out.append(
            {
                "run_id": f"{run:032x}", "waypoint": i % per_run, "kind": str(kinds[i]),
                "severity": str(severities[i]), "note": "generated", "measured_size_mm": None,
                "mission_name": f"outage_{run}", "work_order": f"WO-{run:08d}",
                "label": f"tube {tubes[i]}", "wall": str(walls[i]), "tube": int(tubes[i]),
                "across_mm": 0.0, "elevation_mm": float(elevations[i]), "inspected_at": at,
                "capture_url": None, "created_at": at, "created_by": "bench",
                "updated_at": at, "updated_by": "bench", "etag": f"{i:016x}",
            }
        )  # fmt: skip
    return out


def as_filter(params: dict[str, Any]) -> tuple[FindingFilter, int]:
    """The FindingFilter and offset the API builds from these query parameters."""
    kw = {k: v for k, v in params.items() if k != "offset"}
    for key in ("since", "until"):
        if key in kw:
            kw[key] = datetime.fromisoformat(kw[key]).date()
    for key in ("kind", "severity"):
        if isinstance(kw.get(key), str):
            kw[key] = [kw[key]]
    if "latest_per_place" in kw:
        kw["latest_per_place"] = kw["latest_per_place"] == "true"
    return finding_filter(**kw), int(params.get("offset", 0))


def p95(times: list[float]) -> float:
    return statistics.quantiles(times, n=20)[-1]


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    tmp = Path(tempfile.mkdtemp(prefix="bench_findings_"))
    try:
        data = tmp / "data"
        missions = tmp / "missions"
        missions.mkdir()
        shutil.copy(ROOT / "missions" / "robot.json", missions / "robot.json")
        t0 = time.perf_counter()
        store = FindingStore(data / DATABASE)
        store.insert_many(generate(n))
        print(f"{n:,} findings generated and stored in {time.perf_counter() - t0:.1f} s")
        print(f"load average at the start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        sql: dict[str, float] = {}
        for name, params in QUERIES.items():  # the query alone, on the store's reader
            where, offset = as_filter(params)
            times = []
            for _ in range(REPEATS):
                t = time.perf_counter()
                store.search(where, 50, offset)
                times.append((time.perf_counter() - t) * 1000)
            sql[name] = p95(times)
        store.close()
        settings = Settings(data_dir=data, missions_dir=missions, api_tokens={"bench": "viewer"},
                            enable_scene=False, plan_workers=0)  # fmt: skip
        with TestClient(create_app(settings)) as client:
            print(f"\n| filter ({REPEATS} pages of 50) | rows | HTTP p50, ms | HTTP p95, ms "
                  "| SQL p95, ms |")  # fmt: skip
            print("|---|---:|---:|---:|---:|")
            for name, params in QUERIES.items():
                times = []
                rows = 0
                for _ in range(REPEATS):
                    t = time.perf_counter()
                    r = client.get("/api/v1/findings", params=params, headers=TOKEN)
                    times.append((time.perf_counter() - t) * 1000)
                    assert r.status_code == 200, r.text
                    rows = len(r.json()["findings"])
                print(
                    f"| {name} | {rows} | {statistics.median(times):.1f} | {p95(times):.1f} "
                    f"| {sql[name]:.2f} |"
                )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
