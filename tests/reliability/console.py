"""The real console in a subprocess, on temporary folders and a free loopback port.

``.venv``'s python runs ``python -m app`` with ``CDPR_*`` settings
(real-time clock, no scene), exactly as an installation would start it. The process is
always killed when the ``running_console`` block ends, however it ends. Shared by the
reliability tests and ``bench/crash_loop.py``; every wait is a bounded poll.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import httpx

from tests.e2e.harness import free_port

ROOT = Path(__file__).resolve().parents[2]
OPERATOR = "reliability-operator"
VIEWER = "reliability-viewer"
API = "/api/v1"
T = TypeVar("T")


def wait_for(what: str, probe: Callable[[], T | None], timeout_s: float = 30.0) -> T:
    """Poll ``probe`` every 20 ms until it returns something truthy; TimeoutError naming
    ``what`` (with the last value or error) otherwise."""
    deadline = time.monotonic() + timeout_s
    last: Any = None
    while time.monotonic() < deadline:
        try:
            last = probe()
        except (httpx.TransportError, OSError, KeyError, IndexError) as exc:
            last = exc
        else:
            if last:
                return last
        time.sleep(0.02)
    raise TimeoutError(f"gave up after {timeout_s:g} s waiting for {what} (last: {last!r})")


@dataclass(frozen=True)
class Workdir:
    """A console's folders: its run database and tokens, its missions."""

    root: Path

    @property
    def data(self) -> Path:
        return self.root / "data"

    @property
    def missions(self) -> Path:
        return self.root / "missions"

    @property
    def database(self) -> Path:
        return self.data / "runs.sqlite3"

    @classmethod
    def create(cls, root: Path) -> Workdir:
        work = cls(root)
        work.data.mkdir(parents=True, exist_ok=True)
        work.missions.mkdir(parents=True, exist_ok=True)
        for name in ("robot.json", "paper_example.json"):
            shutil.copy(ROOT / "missions" / name, work.missions / name)
        return work


class Console:
    """One console process: its URL, a client factory, and how to kill it."""

    def __init__(self, process: subprocess.Popen[bytes], base_url: str, log_path: Path) -> None:
        self.process = process
        self.base_url = base_url
        self.log_path = log_path

    def client(self, token: str = OPERATOR, timeout_s: float = 30.0) -> httpx.Client:
        """A new client (one per thread: httpx clients are not shared across threads here)."""
        return httpx.Client(
            base_url=self.base_url + API,
            headers={"Authorization": f"Bearer {token}"},
            timeout=timeout_s,
        )

    @property
    def pid(self) -> int:
        return self.process.pid

    def kill(self) -> int:
        """SIGKILL, and wait for the process to be gone; its return code."""
        if self.process.poll() is None:
            os.kill(self.process.pid, signal.SIGKILL)
        return self.process.wait(timeout=30)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


@contextmanager
def running_console(work: Workdir, clock: str = "realtime") -> Iterator[Console]:
    """Start the console on ``work``'s folders; killed when the block ends."""
    port = free_port()
    env = {
        **os.environ,
        "CDPR_CLOCK": clock,
        "CDPR_API_TOKENS": json.dumps({OPERATOR: "operator", VIEWER: "viewer"}),
        "CDPR_DATA_DIR": str(work.data),
        "CDPR_MISSIONS_DIR": str(work.missions),
        "CDPR_HOST": "127.0.0.1",
        "CDPR_PORT": str(port),
        "CDPR_ENABLE_SCENE": "false",
        "CDPR_LOG_LEVEL": "warning",
        "PYTHONUNBUFFERED": "1",
    }
    log_path = work.root / f"console-{port}.log"
    with log_path.open("wb") as log:
        process = subprocess.Popen(
            [sys.executable, "-m", "app"],  # as `make run` starts it: settings in env
            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
        )  # fmt: skip
    console = Console(process, f"http://127.0.0.1:{port}", log_path)
    try:
        with console.client(timeout_s=5.0) as client:

            def healthy() -> bool:
                if process.poll() is not None:
                    raise RuntimeError(f"the console exited at start:\n{console.log()}")
                return client.get("/health").status_code == 200

            wait_for("the console to answer /health", healthy, timeout_s=60.0)
        yield console
    finally:
        console.kill()


def snapshot(console: Console, timeout_s: float = 10.0) -> dict[str, Any]:
    """One frame of the live telemetry WebSocket (the dispatcher's ``snapshot()``: drive,
    run and the loop's cadence since start)."""
    from websockets.sync.client import connect

    url = console.base_url.replace("http://", "ws://", 1) + API + "/telemetry"
    headers = {"Authorization": f"Bearer {VIEWER}"}
    with connect(url, additional_headers=headers, open_timeout=timeout_s) as socket_:
        frame: dict[str, Any] = json.loads(socket_.recv(timeout=timeout_s))
    return frame


def ok(response: httpx.Response, *statuses: int) -> Any:
    """The JSON body of a response with one of ``statuses`` (200, 201, 202 by default)."""
    wanted = statuses or (200, 201, 202)
    if response.status_code not in wanted:
        raise AssertionError(
            f"{response.request.method} {response.request.url.path}: HTTP "
            f"{response.status_code}, wanted {wanted}: {response.text[:500]}"
        )
    return response.json() if response.content else None


def start_run(client: httpx.Client, mission_name: str = "paper_example") -> str:
    """Acknowledge a latched emergency stop (an earlier trial's), enable, home, plan a saved
    mission and dispatch it; the run id."""
    if ok(client.get("/drive"))["estop_latched_at"]:
        ok(client.post("/drive/reset"))
    ok(client.post("/drive/enable"))
    ok(client.post("/drive/home"))
    plan = ok(client.post("/plans", json={"mission_name": mission_name}))
    run = ok(client.post("/runs", json={"plan_id": plan["plan_id"]}))
    run_id: str = run["run_id"]
    return run_id
