"""The real console as a subprocess: the one way tests and benches start it.

``python -m app`` with ``CDPR_*`` settings, exactly as ``make run`` and an installation
start it, on a folder of its own (``ConsoleFolders``: data, and missions with copies of
the robot and the paper's example) and a free loopback port. Used by the browser tests
(``tests/e2e/harness.py``), the reliability tests and ``bench/crash_loop.py``
(``tests/reliability/console.py``) and the load bench (``bench/load.py``); each wraps the
``ConsoleProcess`` in the client it needs. Only the standard library here, so that a
bench imports it without the test dependencies; every wait is a bounded poll.

A bench run as ``python bench/x.py`` puts the repository on ``sys.path`` first (the
benches do: ``sys.path.insert(0, ROOT)``); pytest finds it as the ``tests`` package.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

ROOT = Path(__file__).resolve().parents[2]
HOST = "127.0.0.1"
HEALTH_PATH = "/api/v1/health"
EXAMPLE_FILES = ("robot.json", "paper_example.json")
T = TypeVar("T")


def free_port(host: str = HOST) -> int:
    """A port nothing listens on now (the console binds it a moment later)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def wait_for(
    what: str,
    probe: Callable[[], T | None],
    timeout_s: float = 120.0,
    *,
    every_s: float = 0.1,
    transient: tuple[type[BaseException], ...] = (OSError, ValueError, KeyError, IndexError),
) -> T:
    """Poll ``probe`` every ``every_s`` until it returns something truthy; an error of the
    ``transient`` kinds counts as "not yet". TimeoutError naming ``what`` (with the last
    value or error) when ``timeout_s`` passes first."""
    deadline = time.monotonic() + timeout_s
    last: object = None
    while time.monotonic() < deadline:
        try:
            value = probe()
        except transient as exc:
            last = exc
        else:
            if value:
                return value
            last = value
        time.sleep(every_s)
    raise TimeoutError(f"gave up after {timeout_s:g} s waiting for {what} (last: {last!r})")


@dataclass(frozen=True)
class ConsoleFolders:
    """A console's folders under ``root``: ``data`` (run database, tokens) and ``missions``."""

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
    def create(cls, root: Path, examples: tuple[str, ...] = EXAMPLE_FILES) -> ConsoleFolders:
        """The folders, with copies of ``examples`` from the repository's missions/."""
        folders = cls(root)
        folders.data.mkdir(parents=True, exist_ok=True)
        folders.missions.mkdir(parents=True, exist_ok=True)
        for name in examples:
            shutil.copy(ROOT / "missions" / name, folders.missions / name)
        return folders


class ConsoleProcess:
    """One console process: where it listens, its log, and how it ends."""

    def __init__(self, process: subprocess.Popen[bytes], port: int, log_path: Path) -> None:
        self.process = process
        self.port = port
        self.base_url = f"http://{HOST}:{port}"
        self.log_path = log_path

    @property
    def pid(self) -> int:
        return self.process.pid

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def exited(self) -> bool:
        return self.process.poll() is not None

    def healthy(self) -> bool:
        """True once GET /api/v1/health answers 200; RuntimeError with the log when the
        process has exited (it will never answer)."""
        if self.exited():
            raise RuntimeError(f"the console exited:\n{self.log()[-4000:]}")
        try:
            with urllib.request.urlopen(self.base_url + HEALTH_PATH, timeout=5) as response:
                return bool(response.status == 200)
        except (urllib.error.URLError, OSError):
            return False

    def wait_healthy(self, timeout_s: float = 120.0) -> None:
        wait_for(f"the console to answer {HEALTH_PATH}", self.healthy, timeout_s)

    def stop(self, grace_s: float = 15.0) -> int:
        """SIGTERM (the lifespan stops the run and the dispatcher), SIGKILL after
        ``grace_s``; the return code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                return self.process.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
        return self.process.wait(timeout=30)

    def kill(self) -> int:
        """SIGKILL, as a power cut would end it; the return code."""
        if self.process.poll() is None:
            os.kill(self.process.pid, signal.SIGKILL)
        return self.process.wait(timeout=30)


def console_env(
    folders: ConsoleFolders,
    port: int,
    tokens: Mapping[str, str],
    *,
    clock: str = "simulated",
    scene: bool = False,
    settings: Mapping[str, str] | None = None,
    inherit_settings: bool = True,
) -> dict[str, str]:
    """The environment of a console on ``folders`` and ``port``; ``settings`` adds or
    overrides ``CDPR_*`` variables; ``inherit_settings=False`` drops the caller's own
    ``CDPR_*`` variables first (a bench measures the defaults, whatever the shell says)."""
    env = {k: v for k, v in os.environ.items() if inherit_settings or not k.startswith("CDPR_")}
    env.update(
        CDPR_CLOCK=clock,
        CDPR_API_TOKENS=json.dumps(dict(tokens)),
        CDPR_DATA_DIR=str(folders.data),
        CDPR_MISSIONS_DIR=str(folders.missions),
        CDPR_HOST=HOST,
        CDPR_PORT=str(port),
        CDPR_VISER_PORT="0",
        CDPR_ENABLE_SCENE="true" if scene else "false",
        PYTHONUNBUFFERED="1",
    )
    env.update(settings or {})
    return env


def start_console(
    folders: ConsoleFolders,
    tokens: Mapping[str, str],
    *,
    clock: str = "simulated",
    scene: bool = False,
    settings: Mapping[str, str] | None = None,
    inherit_settings: bool = True,
    log_path: Path | None = None,
    python: str = sys.executable,
) -> ConsoleProcess:
    """Start ``python -m app`` (not waiting for it: ``wait_healthy``)."""
    port = free_port()
    env = console_env(
        folders,
        port,
        tokens,
        clock=clock,
        scene=scene,
        settings=settings,
        inherit_settings=inherit_settings,
    )
    log_path = log_path or folders.root / f"console-{port}.log"
    with log_path.open("wb") as log:
        process = subprocess.Popen(
            [python, "-m", "app"],  # as `make run` starts it: settings in env
            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
        )  # fmt: skip
    return ConsoleProcess(process, port, log_path)


@contextmanager
def running_console(
    folders: ConsoleFolders,
    tokens: Mapping[str, str],
    *,
    end: str = "stop",
    healthy_within_s: float = 120.0,
    **start: Any,
) -> Iterator[ConsoleProcess]:
    """A started console that answers its health check; ended when the block ends, however
    it ends: ``end="stop"`` (SIGTERM, then SIGKILL) or ``"kill"`` (SIGKILL at once)."""
    if end not in ("stop", "kill"):
        raise ValueError(f"end is 'stop' or 'kill', not {end!r}")
    console = start_console(folders, tokens, **start)
    try:
        console.wait_healthy(healthy_within_s)
        yield console
    finally:
        if end == "kill":
            console.kill()
        else:
            console.stop()
