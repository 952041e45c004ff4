"""Load test of the console while a mission runs in real time (issue 6, "Load").

Run: ``.venv/bin/python bench/load.py [--duration 60] [--json results.json]``.

It starts the real console as a subprocess on a free loopback port (``python -m app``,
realtime clock, no scene, a temporary data and missions folder with copies of
``missions/robot.json`` and ``paper_example.json``), enables and homes the drive and
dispatches the paper's mission (38.7 s; dispatched again whenever a run ends). While it
runs, for ``--duration`` seconds:

- ``--clients`` REST clients (50) each send ``--rate-hz`` requests per second (5, jittered
  0.5..1.5 x the period, never bursting to catch up), a mix of reads (GET runs, one run, drive,
  missions, one plan), plans (POST /plans of a stored mission) and mission saves (GET a
  mission, then PUT it back changed with its version in If-Match; or POST a new one);
- ``--subscribers`` telemetry WebSockets (10) read every frame.

It reports requests per second and p50/p99 latency per route, errors by status (any non-2xx
but the expected 409 and 412), frames per second and the largest gap per subscriber, the
dispatcher's cadence figures (cycles run on a dry setpoint buffer, the worst lateness of a
loop tick behind the wall clock, the ticks and time a drive on wall time would have run
dry) and the drive time against the wall time, and the CPU used
by the server, by this load generator and by the rest of the machine (they share the cores).

The REST clients speak HTTP/1.1 over one keep-alive connection each, through a minimal
client here (``--http raw``, the default): httpx2 (``--http httpx2``) costs about 15 times
the CPU per request, and this process shares the two cores with the server. Figures and
what they led to are in docs/load.md. ``bench/load_missions.py`` plans every mission this
bench sends (each version of each), so that none of its errors is a mission of its own.

``--hog`` keeps core 0 busy with a spinning process throughout; ``--drive-link thread`` runs
the drive's cycle in the console's interpreter, as before the link process (docs/load.md).

Loopback only; every loop is bounded by the duration; the server is killed in ``finally``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import json
import math
import os
import random
import resource
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

try:  # the pinned dev dependency; plain httpx has the same API
    import httpx2 as httpx
except ImportError:  # pragma: no cover
    import httpx  # type: ignore[no-redef]
from websockets.asyncio.client import connect

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the console's harness is shared with the tests
from tests.support import console_process  # noqa: E402
from tests.support.console_process import ConsoleFolders, ConsoleProcess  # noqa: E402

HOST = "127.0.0.1"
API = "/api/v1"
EXPECTED = {409, 412}  # a duplicate mission name, a version someone else changed first
ACTIVE = {"queued", "running", "paused"}
POOL = 6  # stored missions the clients plan and save, each save a new version
RECENT_PLANS = 8  # GET /plans/{id} picks among the 8 most recently planned: in the 16-plan cache
NEW_NAMES = 40  # names POST /missions picks from: 201 the first time, 409 after
# Every version of a mission the clients send has its own first dwell, so that it is a new
# plan: 1 s + 1 ms a version, 1000 of them. Never under 1 s: a dwell is a stop for a picture,
# and the console refuses one shorter than the camera's exposure (robot camera.exposure_ms,
# 5 ms) with a 422; the paper's first waypoint has none of its own, and 0 + 1..4 ms was.
VARIANTS = 1000
VARIANT_DWELL_S = 1.0
VARIANT_STEP_S = 0.001
# Mix of the REST clients' requests (weights): 85 % reads, 5 % plans, 10 % saves.
MIX = {
    "GET /runs": 15,
    "GET /runs/{id}": 20,
    "GET /drive": 20,
    "GET /missions": 10,
    "GET /plans/{id}": 20,
    "POST /plans": 5,
    "save (GET + PUT /missions/{name})": 8,
    "POST /missions": 2,
}
READS = (
    "GET /runs",
    "GET /runs/{id}",
    "GET /drive",
    "GET /missions",
    "GET /plans/{id}",
    "GET /missions/{name}",
)
TARGET_READ_P99_S = 0.100
TARGET_FRAME_HZ = 20.0
TARGET_GAP_S = 0.250
TARGET_TICK_LAG_S = 0.020  # the drive link's own target, with a CPU hog on one core


# --- the console subprocess -----------------------------------------------------------------


def start_console(
    workdir: Path, token: str, plan_workers: int | None, drive_link: str | None = None
) -> ConsoleProcess:
    """The console on its defaults (the shell's own CDPR_* settings dropped): `python -m
    app`, as `make run` starts it, with the HTTP guard and the file limit raised."""
    settings = {} if plan_workers is None else {"CDPR_PLAN_WORKERS": str(plan_workers)}
    if drive_link is not None:
        settings["CDPR_DRIVE_LINK"] = drive_link
    python = ROOT / ".venv" / "bin" / "python"
    return console_process.start_console(
        ConsoleFolders.create(workdir),
        {token: "operator"},
        clock="realtime",
        settings=settings,
        inherit_settings=False,
        log_path=workdir / "console.log",
        python=str(python if python.exists() else sys.executable),
    )


# --- CPU and load figures ---------------------------------------------------------------------

HOG = "import os\nos.sched_setaffinity(0, {0})\nwhile True:\n    pass\n"


def start_hog() -> subprocess.Popen[bytes]:
    """A process that keeps core 0 busy for the whole bench (``--hog``): what a virus scan,
    a backup or a second console does to a plant PC. It counts as "other processes"."""
    return subprocess.Popen([sys.executable, "-c", HOG])


def proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def children_cpu_s(pid: int) -> dict[int, float]:
    """CPU seconds of each child process of ``pid`` (the console's plan worker, the
    multiprocessing resource tracker): a child's time reaches its parent only when reaped."""
    kids: dict[int, float] = {}
    for listing in Path(f"/proc/{pid}/task").glob("*/children"):
        for child in listing.read_text().split():
            with contextlib.suppress(OSError, ValueError, IndexError):
                kids[int(child)] = proc_cpu_s(int(child))
    return kids


def self_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def machine_cpu_s() -> tuple[float, float]:
    """(busy, total) CPU seconds of all cores since boot."""
    values = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = values[3] + values[4]  # idle + iowait
    tick = os.sysconf("SC_CLK_TCK")
    return (sum(values[:8]) - idle) / tick, sum(values[:8]) / tick


def cpu_pressure_s() -> float:
    """Seconds some task waited for a CPU since boot (Linux PSI), 0 where unsupported."""
    try:
        line = Path("/proc/pressure/cpu").read_text().split("\n", 1)[0]
    except OSError:
        return 0.0
    return int(line.rsplit("total=", 1)[1]) / 1e6


@dataclass
class CpuMark:
    wall_s: float
    server_s: float
    load_s: float
    machine_busy_s: float
    machine_total_s: float
    pressure_s: float
    children_s: dict[int, float]

    @classmethod
    def now(cls, server_pid: int) -> CpuMark:
        busy, total = machine_cpu_s()
        return cls(
            time.monotonic(),
            proc_cpu_s(server_pid),
            self_cpu_s(),
            busy,
            total,
            cpu_pressure_s(),
            children_cpu_s(server_pid),
        )


def cpu_between(a: CpuMark, b: CpuMark) -> dict[str, float]:
    wall = b.wall_s - a.wall_s
    cores = (b.machine_total_s - a.machine_total_s) / wall
    machine = (b.machine_busy_s - a.machine_busy_s) / wall
    server, load = (b.server_s - a.server_s) / wall, (b.load_s - a.load_s) / wall
    kids = sum(t - a.children_s.get(pid, 0.0) for pid, t in b.children_s.items()) / wall
    return {
        "cores": round(cores, 2),
        "server_cores": round(server, 3),
        "server_children_cores": round(kids, 3),
        "load_generator_cores": round(load, 3),
        "machine_busy_cores": round(machine, 3),
        "other_processes_cores": round(max(0.0, machine - server - kids - load), 3),
        # share of the time some runnable task waited for a core (ours included)
        "cpu_pressure_some": round((b.pressure_s - a.pressure_s) / wall, 3),
    }


# --- the load --------------------------------------------------------------------------------


@dataclass
class Stats:
    latency_s: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    statuses: dict[str, Counter[str]] = field(default_factory=lambda: defaultdict(Counter))
    offered: int = 0
    behind_schedule_s: list[float] = field(default_factory=list)
    timeline: list[tuple[float, float, str]] = field(default_factory=list)  # start, s, route
    # The first reply of each distinct error ("route status"), with the request that got it:
    # a count alone does not say which field the console refused, nor for which mission.
    first_errors: dict[str, dict[str, Any]] = field(default_factory=dict)

    def keep_first_error(self, route: str, status: str, request: Any, body: bytes) -> None:
        key = f"{route} {status}"
        if key not in self.first_errors:
            self.first_errors[key] = {"request": request, "reply": _reply_text(body)}


@dataclass
class Shared:
    """What the clients know: run ids, plan ids, mission versions (for If-Match)."""

    run_ids: list[str] = field(default_factory=list)
    plan_ids: list[str] = field(default_factory=list)  # in the order they were last planned
    plan_ids_seen: set[str] = field(default_factory=set)
    paper_plan_id: str = ""
    versions: int = 0  # every save and every inline plan of the paper's mission takes the next
    plans_fresh: int = 0  # POST /plans that gave a plan_id not seen before: planned anew
    plans_repeated: int = 0  # ... and that gave one seen before (the console's plan cache)
    runs: list[dict[str, Any]] = field(default_factory=list)  # the runs that ended

    def add_plan(self, plan_id: str) -> bool:
        """Remember ``plan_id`` as the most recently planned (the console's plan cache keeps
        the 16 most recently used: a mission planned again is used again); whether it is
        new. Kept in first-seen order, a re-planned old plan was left behind and evicted
        plans could be picked: 1..6 x 404 on GET /plans/{id} in some runs."""
        if plan_id in self.plan_ids_seen:
            self.plan_ids.remove(plan_id)
            self.plan_ids.append(plan_id)
            return False
        self.plan_ids_seen.add(plan_id)
        self.plan_ids.append(plan_id)
        return True

    def next_version(self) -> int:
        self.versions += 1
        return self.versions


def variant_dwell_s(variant: int) -> float:
    """The first dwell of a mission's ``variant``: 1 s + 1 ms a variant, mod VARIANTS."""
    return VARIANT_DWELL_S + VARIANT_STEP_S * (variant % VARIANTS)


def pool_mission(i: int, variant: int) -> dict[str, Any]:
    """A feasible two-defect mission; the variant changes the first dwell (variant_dwell_s),
    so every version is a different plan."""
    return {
        "schema_version": 1,
        "name": f"load-{i}",
        "waypoints": [
            {
                "x_mm": 400 + 100 * i,
                "y_mm": 900,
                "dwell_s": variant_dwell_s(variant),
                "label": "tube 12",
            },
            {"x_mm": 1300, "y_mm": 1050 - 20 * i, "dwell_s": 2.0, "label": "tube 41"},
        ],
        "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
        "control_rate_hz": 1000,
    }


def paper_version(paper: dict[str, Any], version: int) -> dict[str, Any]:
    """The paper's mission with variant_dwell_s(version) added to its first dwell: a new
    plan each version, and a dwell of 1 s or more (the stored first waypoint has none)."""
    first, *rest = paper["waypoints"]
    first = {**first, "dwell_s": first.get("dwell_s", 0.0) + variant_dwell_s(version)}
    return {**paper, "waypoints": [first, *rest]}


class Reply:
    """What the clients read of a response (the same for both transports)."""

    def __init__(self, status_code: int, headers: dict[str, str], body: bytes) -> None:
        self.status_code = status_code
        self.headers = headers  # lower-case names
        self.body = body

    def json(self) -> Any:
        return json.loads(self.body)


class RawHttp:
    """One keep-alive HTTP/1.1 connection, as one MES client or browser tab keeps one.

    About 15 times cheaper in CPU than httpx2 (0.06 against 0.9 ms a request on this machine),
    which matters when the load generator shares two cores with the server. Bodies are read by
    Content-Length or chunked; a connection the server closed is opened again before the next
    request (never retried mid-request: a POST is sent at most once).
    """

    def __init__(self, host: str, port: int, headers: dict[str, str]) -> None:
        self.host, self.port = host, port
        fixed = "".join(f"{k}: {v}\r\n" for k, v in headers.items())
        self._fixed = f"Host: {host}:{port}\r\n{fixed}"
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None

    async def request(
        self,
        method: str,
        url: str,
        *,
        json: Any = None,
        params: dict[str, Any] | None = None,
        headers: dict[str, str] | None = None,
    ) -> Reply:
        body = b"" if json is None else _json_bytes(json)
        path = API + url + ("?" + urlencode(params) if params else "")
        head = f"{method} {path} HTTP/1.1\r\n{self._fixed}Content-Length: {len(body)}\r\n"
        if json is not None:
            head += "Content-Type: application/json\r\n"
        for k, v in (headers or {}).items():
            head += f"{k}: {v}\r\n"
        async with asyncio.timeout(10.0):
            if self._writer is None or self._reader is None or self._reader.at_eof():
                await self.close()
                self._reader, self._writer = await asyncio.open_connection(self.host, self.port)
            reader, writer = self._reader, self._writer
            try:
                writer.write(head.encode("latin-1") + b"\r\n" + body)
                return await self._response(reader, method)
            except BaseException:
                await self.close()  # a half-read response poisons the connection
                raise

    async def _response(self, reader: asyncio.StreamReader, method: str) -> Reply:
        lines = (await reader.readuntil(b"\r\n\r\n")).decode("latin-1").split("\r\n")
        status = int(lines[0].split(" ", 2)[1])
        headers = {}
        for line in lines[1:]:
            if line:
                name, _, value = line.partition(":")
                headers[name.strip().lower()] = value.strip()
        if "content-length" in headers:
            body = await reader.readexactly(int(headers["content-length"]))
        elif headers.get("transfer-encoding", "").lower() == "chunked":
            parts = []
            while size := int((await reader.readuntil(b"\r\n")).split(b";")[0], 16):
                parts.append(await reader.readexactly(size))
                await reader.readexactly(2)
            await reader.readuntil(b"\r\n")  # no trailers here
            body = b"".join(parts)
        elif status in (204, 304) or method == "HEAD":
            body = b""
        else:
            body = await reader.read()  # until the server closes
        if headers.get("connection", "").lower() == "close":
            await self.close()
        return Reply(status, headers, body)

    async def close(self) -> None:
        writer, self._writer, self._reader = self._writer, None, None
        if writer is not None:
            writer.close()
            with contextlib.suppress(OSError):
                await writer.wait_closed()


class HttpxHttp:
    """The same calls on a shared httpx2 client (``--http httpx2``)."""

    def __init__(self, client: httpx.AsyncClient) -> None:
        self.client = client

    async def request(self, method: str, url: str, **kw: Any) -> Reply:
        r = await self.client.request(method, url, **kw)
        return Reply(r.status_code, {k.lower(): v for k, v in r.headers.items()}, r.content)

    async def close(self) -> None:
        pass


def _reply_text(body: bytes) -> Any:
    """A reply body as JSON when it is JSON (problem+json), else its first 2000 characters."""
    try:
        return json.loads(body)
    except ValueError:
        return body[:2000].decode("utf-8", "replace")


def is_error(status: str) -> bool:
    """Whether a status (or "exception X") counts as an error: not 2xx, not 409 or 412."""
    return not status.startswith("2") and int_or(status) not in EXPECTED


def _json_bytes(value: Any) -> bytes:
    return json.dumps(value, separators=(",", ":")).encode()


TRANSPORT_ERRORS = (
    OSError,
    asyncio.IncompleteReadError,
    asyncio.LimitOverrunError,
    TimeoutError,
    ValueError,
    httpx.HTTPError,
)


class Load:
    def __init__(self, base: str, port: int, token: str, args: argparse.Namespace) -> None:
        self.base = base
        self.port = port
        self.token = token
        self.args = args
        self.headers = {"Authorization": f"Bearer {token}"}
        self.stats = Stats()
        self.driver_stats = Stats()
        self.shared = Shared()
        self.paper = json.loads((ROOT / "missions" / "paper_example.json").read_text())
        self.deadline = 0.0
        self.connections: list[RawHttp | HttpxHttp] = []
        self.httpx: httpx.AsyncClient | None = None
        if args.http == "httpx2":
            limits = httpx.Limits(max_connections=args.clients + 8, max_keepalive_connections=None)
            self.httpx = httpx.AsyncClient(
                base_url=base + API, headers=self.headers, limits=limits, timeout=10.0
            )

    def connection(self) -> RawHttp | HttpxHttp:
        conn: RawHttp | HttpxHttp
        if self.httpx is not None:
            conn = HttpxHttp(self.httpx)
        else:
            conn = RawHttp(HOST, self.port, self.headers)
        self.connections.append(conn)
        return conn

    async def close(self) -> None:
        for conn in self.connections:
            await conn.close()
        if self.httpx is not None:
            await self.httpx.aclose()

    async def call(
        self,
        stats: Stats,
        conn: RawHttp | HttpxHttp,
        route: str,
        method: str,
        url: str,
        **kw: Any,
    ) -> Reply | None:
        start = time.perf_counter()
        try:
            response = await conn.request(method, url, **kw)
        except TRANSPORT_ERRORS as exc:
            stats.statuses[route][f"exception {type(exc).__name__}"] += 1
            return None
        took = time.perf_counter() - start
        stats.latency_s[route].append(took)
        if self.args.timeline is not None:  # the only reader; it costs on every request
            stats.timeline.append((time.monotonic() - took, took, route))
        status = str(response.status_code)
        stats.statuses[route][status] += 1
        if is_error(status):
            stats.keep_first_error(route, status, {"url": url, **kw}, response.body)
        return response

    # --- setup and the run driver ---------------------------------------------------------

    async def setup(self) -> None:
        conn = self.connection()

        async def ok(method: str, url: str, **kw: Any) -> Reply:
            r = await conn.request(method, url, **kw)
            if not 200 <= r.status_code < 300:
                raise RuntimeError(f"setup: {method} {url}: {r.status_code} {r.body[:500]!r}")
            return r

        for path in ("/drive/enable", "/drive/home"):
            await ok("POST", path)
        for i in range(POOL):
            await ok("POST", "/missions", json=pool_mission(i, 0))
            await ok("POST", "/plans", json={"mission": pool_mission(i, 0)})  # it plans
        self.driver_conn = self.connection()
        if not await self.dispatch_paper(self.driver_stats):
            raise RuntimeError(f"setup: the paper mission was not dispatched: {self.driver_stats}")
        for _ in range(100):  # until the run has started (the drive is streaming)
            r = await ok("GET", f"/runs/{self.shared.run_ids[-1]}")
            if r.json()["state"] == "running":
                return
            await asyncio.sleep(0.05)
        raise RuntimeError("the paper mission did not start")

    async def dispatch_paper(self, stats: Stats) -> bool:
        conn = self.driver_conn
        r = await self.call(
            stats,
            conn,
            "POST /plans (driver)",
            "POST",
            "/plans",
            json={"mission_name": "paper_example"},
        )
        if r is None or r.status_code != 201:
            return False
        plan_id = r.json()["plan_id"]
        self.shared.paper_plan_id = plan_id
        self.shared.add_plan(plan_id)
        r = await self.call(
            stats,
            conn,
            "POST /runs (driver)",
            "POST",
            "/runs",
            json={"plan_id": plan_id},
            headers={"Idempotency-Key": uuid.uuid4().hex},
        )
        if r is None or r.status_code != 202:
            return False
        self.shared.run_ids.append(r.json()["run_id"])
        return True

    async def driver(self) -> None:
        """Follow the active run; dispatch the paper's mission again when it ends."""
        conn = self.driver_conn
        while time.monotonic() < self.deadline:
            run_id = self.shared.run_ids[-1]
            r = await self.call(
                self.driver_stats, conn, "GET /runs/{id} (driver)", "GET", f"/runs/{run_id}"
            )
            run = r.json() if r is not None and r.status_code == 200 else None
            if run is not None and run["state"] not in ACTIVE:
                self.shared.runs.append(
                    {k: run[k] for k in ("run_id", "state", "started_at", "ended_at", "reason")}
                )
                while time.monotonic() < self.deadline and not await self.dispatch_paper(
                    self.driver_stats
                ):
                    await asyncio.sleep(0.1)  # 409 while the drive still settles: try again
            await asyncio.sleep(0.25)

    # --- the REST clients -----------------------------------------------------------------

    async def client(self, index: int) -> None:
        rng = random.Random(1000 + index)
        conn = self.connection()
        routes, cum_weights = list(MIX), list(itertools.accumulate(MIX.values()))
        period = 1.0 / self.args.rate_hz if self.args.rate_hz > 0 else 0.0
        next_at = time.monotonic() + rng.uniform(0, period)  # spread the first requests
        while True:
            now = time.monotonic()
            if next_at > now:
                await asyncio.sleep(next_at - now)
            else:
                self.stats.behind_schedule_s.append(now - next_at)
            if time.monotonic() >= self.deadline:
                return
            next_at = max(next_at, time.monotonic()) + period * rng.uniform(0.5, 1.5)
            self.stats.offered += 1
            await self.one(conn, rng.choices(routes, cum_weights=cum_weights)[0], rng)

    async def one(self, conn: RawHttp | HttpxHttp, route: str, rng: random.Random) -> None:
        s, shared = self.stats, self.shared
        if route == "GET /runs":
            await self.call(s, conn, route, "GET", "/runs", params={"limit": 20})
        elif route == "GET /runs/{id}":
            await self.call(s, conn, route, "GET", f"/runs/{rng.choice(shared.run_ids[-5:])}")
        elif route == "GET /drive":
            await self.call(s, conn, route, "GET", "/drive")
        elif route == "GET /missions":
            await self.call(s, conn, route, "GET", "/missions")
        elif route == "GET /plans/{id}":
            plan_id = rng.choice(shared.plan_ids[-RECENT_PLANS:])
            await self.call(s, conn, route, "GET", f"/plans/{plan_id}")
        elif route == "POST /plans":
            # A stored mission by name (changed by the saves since it was last planned, most
            # of the time), or the paper's inline with a new first dwell: real planning work,
            # not the console's plan cache (counted in plans_fresh / plans_repeated).
            pick = rng.randrange(POOL + 1)
            if pick < POOL:
                body: dict[str, Any] = {"mission_name": f"load-{pick}"}
            else:
                body = {"mission": paper_version(self.paper, shared.next_version())}
            r = await self.call(s, conn, route, "POST", "/plans", json=body)
            if r is not None and r.status_code == 201:
                plan_id = r.json()["plan_id"]
                if shared.add_plan(plan_id):
                    shared.plans_fresh += 1
                else:
                    shared.plans_repeated += 1
        elif route == "POST /missions":
            body = pool_mission(rng.randrange(POOL), rng.randrange(2))
            body["name"] = f"load-new-{rng.randrange(NEW_NAMES)}"
            await self.call(s, conn, route, "POST", "/missions", json=body)
        else:  # a save: read the mission and its version, write it back changed
            i = rng.randrange(POOL)
            r = await self.call(s, conn, "GET /missions/{name}", "GET", f"/missions/load-{i}")
            if r is None or r.status_code != 200:
                return
            await self.call(
                s,
                conn,
                "PUT /missions/{name}",
                "PUT",
                f"/missions/load-{i}",
                json=pool_mission(i, shared.next_version()),
                headers={"If-Match": r.headers["etag"]},
            )

    # --- the telemetry subscribers ----------------------------------------------------------

    async def subscriber(self, index: int, out: dict[str, Any]) -> None:
        url = f"ws://{self.base.split('://', 1)[1]}{API}/telemetry?token={self.token}"
        arrivals: list[float] = []
        frames: list[tuple[float, float, dict[str, Any]]] = []  # (sent_at_s, drive t_s, cadence)
        try:
            async with connect(url, max_queue=None, open_timeout=10) as ws:
                out["connected"] = True
                while time.monotonic() < self.deadline:
                    try:
                        text = await asyncio.wait_for(ws.recv(), self.deadline - time.monotonic())
                    except TimeoutError:
                        break
                    arrivals.append(time.monotonic())
                    frame = json.loads(text)
                    frames.append((frame["sent_at_s"], frame["drive"]["t_s"], frame["cadence"]))
        except Exception as exc:  # reported, never hidden
            out["error"] = f"{type(exc).__name__}: {exc}"
        out["arrivals"] = arrivals
        out["frames"] = frames

    async def loop_monitor(self, out: list[float]) -> None:
        """How late this process's own event loop wakes up (is the load generator starved?)."""
        while time.monotonic() < self.deadline:
            start = time.monotonic()
            await asyncio.sleep(0.01)
            out.append(time.monotonic() - start - 0.01)


# --- reporting ------------------------------------------------------------------------------


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    rank = max(0, min(len(ordered) - 1, round(q / 100 * len(ordered) + 0.5) - 1))
    return ordered[rank]


def route_table(stats: Stats, duration_s: float) -> list[dict[str, Any]]:
    rows = []
    for route in sorted(stats.statuses):
        lat = stats.latency_s.get(route, [])
        codes = stats.statuses[route]
        errors = {c: n for c, n in codes.items() if is_error(c)}
        rows.append(
            {
                "route": route,
                "requests": sum(codes.values()),
                "rps": round(sum(codes.values()) / duration_s, 2),
                "p50_ms": round(percentile(lat, 50) * 1000, 1),
                "p99_ms": round(percentile(lat, 99) * 1000, 1),
                "max_ms": round(max(lat, default=float("nan")) * 1000, 1),
                "expected_409_412": sum(n for c, n in codes.items() if int_or(c) in EXPECTED),
                "errors": errors,
            }
        )
    return rows


def int_or(code: str) -> int:
    return int(code) if code.isdigit() else -1


def subscriber_figures(sub: dict[str, Any], t0: float, t1: float) -> dict[str, Any]:
    arrivals = [t for t in sub.get("arrivals", []) if t0 <= t <= t1]
    frames = sub.get("frames", [])
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:], strict=False)]
    sent = [f[0] for f in frames]
    sent_gaps = [b - a for a, b in zip(sent, sent[1:], strict=False)]
    span = arrivals[-1] - arrivals[0] if len(arrivals) > 1 else float("nan")
    return {
        "frames": len(arrivals),
        "frames_per_s": round((len(arrivals) - 1) / span, 2) if len(arrivals) > 1 else 0.0,
        "largest_gap_ms": round(max(gaps, default=float("nan")) * 1000, 1),
        "p99_gap_ms": round(percentile(gaps, 99) * 1000, 1),
        "largest_send_gap_ms": round(max(sent_gaps, default=float("nan")) * 1000, 1),
        "error": sub.get("error"),
    }


def drive_clock(frames: list[tuple[float, float, dict[str, Any]]]) -> dict[str, float]:
    """Drive time against wall time over the frames: does the drive keep up with the clock?"""
    if len(frames) < 2:
        return {}
    (w0, d0, _), (w1, d1, _) = frames[0], frames[-1]
    lag = [(w - w0) - (d - d0) for w, d, _ in frames]
    return {
        "wall_s": round(w1 - w0, 3),
        "drive_s": round(d1 - d0, 3),
        "drive_behind_wall_end_ms": round(lag[-1] * 1000, 1),
        "drive_behind_wall_max_ms": round(max(lag) * 1000, 1),
    }


def print_report(result: dict[str, Any]) -> None:
    print(
        f"\nload: {result['clients']} REST clients at {result['rate_hz']} Hz each, "
        f"{result['subscribers']} telemetry subscribers, {result['duration_s']} s "
        f"({result['http']} HTTP client); drive link: {result['drive_link']}"
        + ("; a CPU hog spins on core 0" if result["hog"] else "")
    )
    print(
        f"machine: {result['machine']['cores']} cores, load average before "
        f"{result['loadavg']['before']}, during {result['loadavg']['during_max']} (max), "
        f"after {result['loadavg']['after']}"
    )
    cpu = result["cpu"]
    print(
        f"cpu (cores busy): server {cpu['server_cores']}, its plan worker and drive link "
        f"{cpu['server_children_cores']}, load generator "
        f"{cpu['load_generator_cores']}, other processes {cpu['other_processes_cores']}, "
        f"machine {cpu['machine_busy_cores']} of {cpu['cores']}; CPU pressure (some) "
        f"{cpu['cpu_pressure_some']:.0%}"
    )
    print(
        f"load generator event loop: p99 wake-up delay {result['load_loop_p99_ms']} ms, "
        f"max {result['load_loop_max_ms']} ms; offered {result['offered_rps']} req/s"
    )
    print(
        f"\n{'route':38} {'req':>6} {'rps':>7} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} "
        f"{'409/412':>7}  errors"
    )
    for row in result["routes"] + result["driver_routes"]:
        print(
            f"{row['route']:38} {row['requests']:6d} {row['rps']:7.1f} {row['p50_ms']:7.1f} "
            f"{row['p99_ms']:7.1f} {row['max_ms']:7.1f} {row['expected_409_412']:7d}  "
            f"{row['errors'] or '-'}"
        )
    total = result["total"]
    print(
        f"{'all client requests':38} {total['requests']:6d} {total['rps']:7.1f} "
        f"{total['p50_ms']:7.1f} {total['p99_ms']:7.1f} {total['max_ms']:7.1f}"
    )
    print("\ntelemetry subscribers:")
    for i, sub in enumerate(result["subscribers_figures"]):
        print(
            f"  #{i}: {sub['frames_per_s']:.2f} frames/s, largest gap {sub['largest_gap_ms']} "
            f"ms (p99 {sub['p99_gap_ms']} ms; between sent_at_s {sub['largest_send_gap_ms']} "
            f"ms){' ' + sub['error'] if sub['error'] else ''}"
        )
    print(f"\ncadence (dispatcher, since start): {result['cadence']}")
    cadence, before = result["cadence"], result["cadence_at_load_start"]
    if "wall_clock_underrun_ticks" in cadence:  # the simulator waits; a real drive would not
        ticks = cadence["wall_clock_underrun_ticks"] - before.get("wall_clock_underrun_ticks", 0)
        dry_s = cadence["wall_clock_starved_s"] - before.get("wall_clock_starved_s", 0.0)
        print(
            f"a drive on wall time would have run dry: {ticks} tick(s), {dry_s * 1000:.1f} ms "
            f"in the load's window (since start: {cadence['wall_clock_underrun_ticks']} "
            f"tick(s), {cadence['wall_clock_starved_s'] * 1000:.1f} ms)"
        )
    print(f"drive clock: {result['drive_clock']}")
    plans = result["plans"]
    print(
        f"POST /plans by the clients: {plans['fresh']} planned anew, {plans['repeated']} "
        "answered from the plan cache (a mission unchanged since it was last planned)"
    )
    print(f"runs during the test: {result['runs']}")
    for key, first in result["first_errors"].items():
        print(f"\nfirst {key}: request {json.dumps(first['request'])}")
        print(f"  reply {json.dumps(first['reply'])}")
    print("\ntargets:")
    for name, ok in result["targets"].items():
        print(f"  {'met   ' if ok else 'MISSED'} {name}")


async def run_load(
    args: argparse.Namespace, port: int, token: str, pid: int, on_start: Any = None
) -> dict[str, Any]:
    base = f"http://{HOST}:{port}"
    load = Load(base, port, token, args)
    try:
        await load.setup()
        subs: list[dict[str, Any]] = [{} for _ in range(args.subscribers)]
        loop_lag: list[float] = []
        # 2 s for the sockets to open, the warm-up, then the measured duration
        load.deadline = time.monotonic() + 2.0 + args.warmup + args.duration
        sub_tasks = [asyncio.create_task(load.subscriber(i, subs[i])) for i in range(len(subs))]
        await asyncio.sleep(2.0)
        loadavg_before = [round(v, 2) for v in os.getloadavg()]
        tasks = [asyncio.create_task(load.client(i)) for i in range(args.clients)]
        tasks += [
            asyncio.create_task(load.driver()),
            asyncio.create_task(load.loop_monitor(loop_lag)),
        ]
        if args.warmup > 0:  # the same load, not counted
            await asyncio.sleep(args.warmup)
            load.stats, load.driver_stats = Stats(), Stats()
            loop_lag.clear()
        t0, mark0 = time.monotonic(), CpuMark.now(pid)
        if on_start is not None:
            on_start()
        during: list[list[float]] = []
        while time.monotonic() < load.deadline:
            await asyncio.sleep(min(5.0, max(0.0, load.deadline - time.monotonic())))
            during.append([round(v, 2) for v in os.getloadavg()])
        t1, mark1 = time.monotonic(), CpuMark.now(pid)
        await asyncio.wait_for(asyncio.gather(*tasks, *sub_tasks), 30)
        loadavg_after = [round(v, 2) for v in os.getloadavg()]
    finally:
        await load.close()
    duration = t1 - t0
    all_lat = [v for r, lats in load.stats.latency_s.items() for v in lats]
    read_lat = {r: load.stats.latency_s.get(r, []) for r in READS}
    errors: Counter[str] = Counter()
    for stats in (load.stats, load.driver_stats):
        for codes in stats.statuses.values():
            for code, n in codes.items():
                if is_error(code):
                    errors[code] += n
    sub_figures = [subscriber_figures(s, t0, t1) for s in subs]
    last_cadences = [s["frames"][-1][2] for s in subs if s.get("frames")]
    first_cadences: list[dict[str, Any]] = [  # the first frame of the load's window
        next((f[2] for a, f in zip(s["arrivals"], s["frames"], strict=True) if a >= t0), {})
        for s in subs
        if s.get("frames")
    ]
    cadence = max(last_cadences, key=lambda c: c["run_ticks"]) if last_cadences else {}
    clock = drive_clock(max((s.get("frames", []) for s in subs), key=len))
    lookahead = cadence.get("lookahead_s", 0.1)
    result: dict[str, Any] = {
        "command": " ".join(sys.argv),
        "http": args.http,
        "hog": bool(args.hog),
        "drive_link": args.drive_link or "process (default)",
        "clients": args.clients,
        "rate_hz": args.rate_hz,
        "subscribers": args.subscribers,
        "duration_s": round(duration, 2),
        "warmup_s": args.warmup,
        "machine": {"cores": os.cpu_count(), "python": sys.version.split()[0]},
        "loadavg": {
            "before": loadavg_before,
            "during_max": max(during, key=lambda v: v[0]) if during else None,
            "during": during,
            "after": loadavg_after,
        },
        "cpu": cpu_between(mark0, mark1),
        "offered_rps": round(load.stats.offered / duration, 1),
        "plans": {"fresh": load.shared.plans_fresh, "repeated": load.shared.plans_repeated},
        "behind_schedule_p99_ms": round(percentile(load.stats.behind_schedule_s, 99) * 1000, 1)
        if load.stats.behind_schedule_s
        else 0.0,
        "load_loop_p99_ms": round(percentile(loop_lag, 99) * 1000, 1),
        "load_loop_max_ms": round(max(loop_lag, default=0.0) * 1000, 1),
        "routes": route_table(load.stats, duration),
        "driver_routes": route_table(load.driver_stats, duration),
        "total": {
            "requests": len(all_lat),
            "rps": round(len(all_lat) / duration, 1),
            "p50_ms": round(percentile(all_lat, 50) * 1000, 1),
            "p99_ms": round(percentile(all_lat, 99) * 1000, 1),
            "max_ms": round(max(all_lat, default=0.0) * 1000, 1),
        },
        "errors": dict(errors),
        "first_errors": {**load.stats.first_errors, **load.driver_stats.first_errors},
        "subscribers_figures": sub_figures,
        "cadence_at_load_start": max(first_cadences, key=lambda c: c["run_ticks"], default={}),
        "cadence": cadence,
        "drive_clock": clock,
        "runs": load.shared.runs + [{"run_id": load.shared.run_ids[-1], "state": "active at end"}],
    }
    if args.timeline is not None:  # every request: monotonic start, latency, route
        args.timeline.write_text(json.dumps(load.stats.timeline + load.driver_stats.timeline))
    worst_read_p99 = max((percentile(v, 99) for v in read_lat.values() if v), default=0.0)
    result["targets"] = {
        "no errors": not errors,
        f"p99 under {TARGET_READ_P99_S * 1000:g} ms for every read route "
        f"(worst {worst_read_p99 * 1000:.1f} ms)": worst_read_p99 < TARGET_READ_P99_S,
        f"telemetry at {TARGET_FRAME_HZ:g} Hz or more on every subscriber": all(
            s["frames_per_s"] >= TARGET_FRAME_HZ and not s["error"] for s in sub_figures
        ),
        f"no telemetry gap over {TARGET_GAP_S * 1000:g} ms": all(
            s["largest_gap_ms"] <= TARGET_GAP_S * 1000 for s in sub_figures
        ),
        "no setpoint cycle missed (no cycle on a dry buffer, no tick later than the "
        f"{lookahead * 1000:g} ms lookahead)": bool(cadence)
        and cadence["buffer_underrun_cycles"] == 0
        and cadence["max_tick_lag_s"] < lookahead,
        f"worst tick lag at most {TARGET_TICK_LAG_S * 1000:g} ms, 0 dry cycles "
        f"(worst {cadence.get('max_tick_lag_s', math.nan) * 1000:.1f} ms"
        f"{', CPU hog on core 0' if args.hog else ''})": bool(cadence)
        and cadence["buffer_underrun_cycles"] == 0
        and cadence["max_tick_lag_s"] <= TARGET_TICK_LAG_S,
    }
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of load (1..600)")
    parser.add_argument(
        "--warmup", type=float, default=0.0, help="seconds of the same load before, not counted"
    )
    parser.add_argument("--clients", type=int, default=50, help="REST clients (1..200)")
    parser.add_argument(
        "--rate-hz", type=float, default=5.0, help="requests per second per client; 0: back to back"
    )
    parser.add_argument("--subscribers", type=int, default=10, help="telemetry WebSockets (0..50)")
    parser.add_argument(
        "--http",
        choices=("raw", "httpx2"),
        default="raw",
        help="REST transport: a minimal keep-alive client (cheap) or httpx2",
    )
    parser.add_argument(
        "--plan-workers",
        type=int,
        choices=range(9),
        help="the console's CDPR_PLAN_WORKERS (default: its own default, 1; 0 plans in the "
        "request's thread)",
    )
    parser.add_argument(
        "--hog", action="store_true", help="keep core 0 busy with a spinning process throughout"
    )
    parser.add_argument(
        "--drive-link",
        choices=("process", "thread"),
        help="the console's CDPR_DRIVE_LINK (default: its own, process; thread: the drive's "
        "cycle in the console's interpreter, as before the link process)",
    )
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder (logs)")
    parser.add_argument("--timeline", type=Path, help="write every request's start and latency")
    parser.add_argument(
        "--py-spy", type=Path, dest="py_spy", help="profile the server into this file (folded)"
    )
    parser.add_argument(
        "--py-spy-gil", action="store_true", help="profile only the thread holding the GIL"
    )
    args = parser.parse_args()
    if not (
        0 <= args.warmup <= 120
        and 1 <= args.duration <= 600
        and 1 <= args.clients <= 200
        and 0 <= args.subscribers <= 50
        and 0 <= args.rate_hz <= 100
    ):
        parser.error("duration 1..600 s, clients 1..200, subscribers 0..50, rate 0..100 Hz")
    token = secrets.token_urlsafe(24)
    workdir = Path(tempfile.mkdtemp(prefix="cdpr-load-"))
    hog = start_hog() if args.hog else None
    console = start_console(workdir, token, args.plan_workers, args.drive_link)
    proc, port, log_path = console.process, console.port, console.log_path
    profiler: subprocess.Popen[bytes] | None = None
    try:
        console.wait_healthy(timeout_s=60.0)

        def start_profiler() -> None:
            nonlocal profiler
            if args.py_spy is not None:
                spy = ROOT / ".venv" / "bin" / "py-spy"
                profiler = subprocess.Popen(
                    [
                        str(spy),
                        "record",
                        "--pid",
                        str(proc.pid),
                        "--duration",
                        str(round(args.duration)),
                        "--rate",
                        "200",
                        "--nonblocking",
                        "--threads",
                        *(["--gil"] if args.py_spy_gil else []),
                        "--format",
                        "raw",
                        "--output",
                        str(args.py_spy),
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )

        result = asyncio.run(run_load(args, port, token, proc.pid, start_profiler))
        if profiler is not None:
            profiler.wait(30)
        with open(log_path, "rb") as log:
            result["server_log_lines"] = sum(1 for _ in log)
        print_report(result)
        if args.json:
            args.json.write_text(json.dumps(result, indent=1) + "\n")
    finally:
        if profiler is not None and profiler.poll() is None:
            profiler.kill()
            profiler.wait(5)
        console.stop()
        if hog is not None:
            hog.kill()
            hog.wait(5)
        if args.keep:
            print(f"kept {workdir}")
        else:
            shutil.rmtree(workdir, ignore_errors=True)


if __name__ == "__main__":
    main()
