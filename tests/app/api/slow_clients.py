"""The console started as ``python -m app`` in a subprocess (optionally under a low
open-file limit, or serving https), and a hostile crowd for its slow-request guards: many
loopback connections that send half their headers, or a body's first byte, and no more.

Shared by tests/app/api/test_slow_flood.py, test_tls.py and bench/slow_flood.py.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import ssl
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

from tests.e2e.harness import free_port, wait_for

ROOT = Path(__file__).resolve().parents[3]
OPERATOR_TOKEN = "flood-operator"
PARTIAL_HEADERS = b"POST /api/v1/estop HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: "
PARTIAL_BODY = (
    b"POST /api/v1/plans HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
    b"Content-Length: 1000\r\n\r\n{"
)


@dataclass
class Served:
    base_url: str
    port: int
    process: subprocess.Popen[bytes]
    log_path: Path
    verify: ssl.SSLContext | bool = True  # https: trusts the console's own certificate

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


@contextmanager
def console_process(
    workdir: Path, file_limit: int | None = None, **settings: str
) -> Iterator[Served]:
    """``python -m app`` on a free loopback port, no scene, simulated clock; killed after.
    With ``tls="self_signed"`` it serves https, and ``verify`` trusts its certificate."""
    missions, data = workdir / "missions", workdir / "data"
    missions.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "missions" / "robot.json", missions / "robot.json")
    port = free_port()
    env = {
        **os.environ,
        "CDPR_CLOCK": "simulated",
        "CDPR_API_TOKENS": json.dumps({OPERATOR_TOKEN: "operator"}),
        "CDPR_DATA_DIR": str(data),
        "CDPR_MISSIONS_DIR": str(missions),
        "CDPR_HOST": "127.0.0.1",
        "CDPR_PORT": str(port),
        "CDPR_ENABLE_SCENE": "false",
        "CDPR_LOG_LEVEL": "warning",
        "PYTHONUNBUFFERED": "1",
        **{f"CDPR_{name.upper()}": value for name, value in settings.items()},
    }
    command = [sys.executable, "-m", "app"]
    if file_limit is not None:  # soft and hard: the console cannot raise it
        command = ["prlimit", f"--nofile={file_limit}:{file_limit}", *command]
    log_path = workdir / f"console-{port}.log"
    with log_path.open("wb") as log:
        process = subprocess.Popen(command, cwd=ROOT, env=env, stdout=log, stderr=log)
    tls = settings.get("tls") == "self_signed"
    served = Served(f"{'https' if tls else 'http'}://127.0.0.1:{port}", port, process, log_path)
    cert = data / "tls" / "cert.pem"
    try:

        def healthy() -> bool:
            if process.poll() is not None:
                raise RuntimeError(f"the console exited at start:\n{served.log()}")
            if tls and not isinstance(served.verify, ssl.SSLContext):
                if not cert.is_file():
                    return False
                served.verify = ssl.create_default_context(cafile=cert)
            url = served.base_url + "/api/v1/health"
            try:
                return httpx.get(url, timeout=5, verify=served.verify).status_code == 200
            except httpx.TransportError:
                return False

        wait_for("the console to answer /api/v1/health", healthy, timeout_s=60)
        yield served
    finally:
        process.terminate()
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=5)


def open_slow(port: int, count: int, opening: bytes) -> list[socket.socket]:
    """``count`` connections that each sent ``opening`` and nothing more (refused ones are
    not counted: under a file limit the server may close some at once)."""
    crowd = []
    for _ in range(count):
        sock = socket.socket()
        sock.settimeout(5)
        try:
            sock.connect(("127.0.0.1", port))
            sock.sendall(opening)
        except OSError:
            sock.close()
            continue
        crowd.append(sock)
    return crowd


def closed_by_server(sock: socket.socket, within_s: float) -> bytes | None:
    """What the server sent before closing ``sock`` (b"" for nothing), or None if it is
    still open after ``within_s``."""
    sock.settimeout(min(0.5, within_s))
    received = b""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            chunk = sock.recv(65536)
        except TimeoutError:
            continue
        except OSError:  # reset: closed
            return received
        if not chunk:
            return received
        received += chunk
    return None


def estop(base_url: str, timeout_s: float = 10.0) -> tuple[int, float]:
    """POST /api/v1/estop on a fresh connection: its status and how long it took."""
    started = time.perf_counter()
    response = httpx.post(
        base_url + "/api/v1/estop",
        headers={"Authorization": f"Bearer {OPERATOR_TOKEN}"},
        timeout=timeout_s,
    )
    return response.status_code, time.perf_counter() - started


def close_all(crowd: list[socket.socket]) -> None:
    for sock in crowd:
        sock.close()
