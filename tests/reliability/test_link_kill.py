"""SIGKILL of the drive link process alone, in the real console (``python -m app``, real
time): the run it carried is interrupted in words, the console keeps answering, a new link
process takes over and the next run completes. The SIGKILL of the whole console is
test_crash_restart.py's."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

from .console import Workdir, ok, running_console, start_run, wait_for

SHORT = {
    "name": "two_tubes",
    "waypoints": [
        {"x_mm": 1000, "y_mm": 1000},
        {"x_mm": 1300, "y_mm": 950, "dwell_s": 0.2, "label": "tube 7"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 150, "a_max_mm_s2": 300},
}


def test_killing_only_the_link_process_interrupts_the_run_and_the_console_goes_on(
    tmp_path: Path,
) -> None:
    work = Workdir.create(tmp_path)
    with running_console(work) as console, console.client() as client:
        link = ok(client.get("/drive"))["link"]
        assert link["runs_in"] == "process" and link["paced"] and link["starts"] == 1
        assert link["pid"] != console.pid
        run_id = start_run(client)  # the paper's mission: 38 s, killed long before its end

        def run() -> dict[str, Any]:
            answer: dict[str, Any] = ok(client.get(f"/runs/{run_id}"))
            return answer

        wait_for("the run under way", lambda: run()["progress"] > 0.05 or None)
        os.kill(link["pid"], signal.SIGKILL)
        killed_at = time.monotonic()
        ended = wait_for("the run interrupted", lambda: r if (r := run())["stopping"] is False
                         and r["state"] == "interrupted" else None)  # fmt: skip
        interrupted_s = time.monotonic() - killed_at
        assert "the drive link was lost" in ended["reason"], ended["reason"]
        assert "exit code -9" in ended["reason"], ended["reason"]
        assert ok(client.get("/health"))  # the console answered throughout
        events = [e["message"] for e in ok(client.get(f"/runs/{run_id}/events"))["events"]]
        assert any("the drive link restarts" in message for message in events), events
        drive = wait_for("a new link", lambda: d if (d := ok(client.get("/drive")))["link"][
            "starts"] == 2 and d["link"]["lost"] is None else None)  # fmt: skip
        assert drive["link"]["pid"] != link["pid"]
        assert drive["state"] == "switch_on_disabled" and not drive["homed"]
        ok(client.post("/missions", json=SHORT))
        again = start_run(client, "two_tubes")
        done = wait_for("the next run", lambda: r if (r := ok(client.get(f"/runs/{again}")))[
            "state"] == "completed" and not r["stopping"] else None, timeout_s=60)  # fmt: skip
        assert done["reason"].startswith("completed: final position error")
    assert interrupted_s < 5.0, interrupted_s
