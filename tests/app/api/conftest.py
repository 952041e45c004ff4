"""An app on temporary folders, through create_app, with the lifespan running."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import uvicorn
from fastapi import FastAPI

from tests.support.console_process import free_port
from tests.support.rest import OPERATOR as OPERATOR
from tests.support.rest import VIEWER as VIEWER

ROOT = Path(__file__).resolve().parents[3]


@contextmanager
def serving(app: FastAPI, **config: Any) -> Iterator[int]:
    """``app`` under a real uvicorn in a thread of this process, on a free loopback port."""
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, **config))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.05)
    try:
        yield port
    finally:
        server.should_exit = True
        thread.join(timeout=30)
