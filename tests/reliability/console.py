"""The real console in a subprocess, on temporary folders and a free loopback port.

``.venv``'s python runs ``python -m app`` with ``CDPR_*`` settings
(real-time clock, no scene), exactly as an installation would start it
(``tests.support.console_process``, the one way tests and benches start it). The process is
always killed when the ``running_console`` block ends, however it ends. Shared by the
reliability tests and ``bench/crash_loop.py``; every wait is a bounded poll.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import httpx

from tests.support import console_process
from tests.support.console_process import ConsoleFolders, ConsoleProcess

OPERATOR = "reliability-operator"
VIEWER = "reliability-viewer"
API = "/api/v1"
T = TypeVar("T")


def wait_for(what: str, probe: Callable[[], T | None], timeout_s: float = 30.0) -> T:
    """Poll ``probe`` every 20 ms until it returns something truthy; TimeoutError naming
    ``what`` (with the last value or error) otherwise."""
    transient = (httpx.TransportError, OSError, KeyError, IndexError)
    return console_process.wait_for(what, probe, timeout_s, every_s=0.02, transient=transient)


# A console's folders: its run database and tokens, its missions.
Workdir = ConsoleFolders


class Console:
    """One console process: its URL, a client factory, and how to kill it."""

    def __init__(self, process: ConsoleProcess) -> None:
        self.process = process
        self.base_url = process.base_url
        self.log_path = process.log_path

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
        return self.process.kill()

    def log(self) -> str:
        return self.process.log()


@contextmanager
def running_console(work: Workdir, clock: str = "realtime") -> Iterator[Console]:
    """Start the console on ``work``'s folders; killed when the block ends."""
    with console_process.running_console(
        work,
        {OPERATOR: "operator", VIEWER: "viewer"},
        clock=clock,
        settings={"CDPR_LOG_LEVEL": "warning"},
        end="kill",
        healthy_within_s=60.0,
    ) as process:
        yield Console(process)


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
