"""The viser port as an attacker sees it (issue 19), and what the gate costs.

Run: ``.venv/bin/python bench/scene_port_probe.py``. Starts the console in-process
(create_app, simulated drive), then:

- hammers viser's port directly with ``ATTEMPTS`` WebSocket handshakes that skip the proxy
  (no key, a foreign Origin, a wrong key, the right key from a browser), each followed by
  the Enable click if it got in; prints how many got in (must be 0), the refusals per second
  and the drive state before and after (must stay ``switch_on_disabled``);
- times ``OPENS`` proxied opens of the scene (cookie, own Origin): the median time to the
  first frame, with the key check in the path.
"""

from __future__ import annotations

import logging
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fastapi.testclient import TestClient  # noqa: E402

from app.main import create_app  # noqa: E402
from app.scene import gate  # noqa: E402
from app.settings import Settings  # noqa: E402
from tests.app.scene.test_scene_gate import PROTOCOL, enable_click, try_direct  # noqa: E402

ATTEMPTS = 400
OPENS = 20


def main() -> None:
    logging.getLogger("cdpr.scene").setLevel(logging.ERROR)  # one refusal line per attempt
    with tempfile.TemporaryDirectory() as tmp:
        missions = Path(tmp) / "missions"
        missions.mkdir()
        shutil.copy(ROOT / "missions" / "robot.json", missions / "robot.json")
        settings = Settings(
            data_dir=Path(tmp) / "data",
            missions_dir=missions,
            api_tokens={"op-token": "operator"},
            clock="simulated",
            enable_scene=True,
        )
        with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as client:
            services = client.app.state.services  # type: ignore[attr-defined]
            scene = services.scene
            frames = enable_click(scene)
            variants = [
                None,
                {"Origin": "https://evil.example"},
                {gate.KEY_HEADER: "guessed"},
                {**scene.upstream_headers, "Origin": "http://127.0.0.1:8000"},
            ]
            before = services.drive.telemetry().state
            started = time.perf_counter()
            statuses = [
                try_direct(scene.port, frames, variants[i % len(variants)]) for i in range(ATTEMPTS)
            ]
            took_s = time.perf_counter() - started
            after = services.drive.telemetry().state
            got_in = sum(status != 403 for status in statuses)
            print(f"direct handshakes: {ATTEMPTS}, got in: {got_in}, "
                  f"{ATTEMPTS / took_s:.0f} refusals/s; drive {before} -> {after}")  # fmt: skip

            client.post("/login", json={"token": "op-token"})
            headers = {"cookie": "cdpr_token=op-token", "origin": "http://testserver"}
            opens_ms = []
            for _ in range(OPENS):
                t0 = time.perf_counter()
                with client.websocket_connect(
                    "/scene", subprotocols=[PROTOCOL], headers=headers
                ) as ws:
                    ws.receive_bytes()
                opens_ms.append(1000 * (time.perf_counter() - t0))
            print(f"proxied scene opens: {OPENS}, median to first frame "
                  f"{statistics.median(opens_ms):.1f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
