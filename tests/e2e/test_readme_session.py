"""The README's curl session, run as pasted, twice in a row against one console.

Only the address changes (the console under test listens on a free port, not 8000);
the token comes from ``data/api_token`` in the folder the session runs in, as after
``make run``. The second session must work too: it finds the mission stored, replaces
it, and dispatches a new run under a new idempotency key.
"""

from __future__ import annotations

import json
import re
import subprocess
import time
from pathlib import Path

from tests.e2e.harness import OPERATOR_TOKEN, ROOT, running_console

MARK = "<!-- readme-session -->"


def readme_session() -> str:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```sh\n(.*?)```", text[text.index(MARK) :], re.S)
    assert block is not None, "the README lost its session block"
    return block.group(1)


def run_session(script: str, cwd: Path) -> str:
    done = subprocess.run(
        ["bash", "-c", script], cwd=cwd, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr + done.stdout
    assert done.stderr == "", done.stderr
    return done.stdout


def test_the_readme_session_runs_twice_as_pasted(tmp_path: Path) -> None:
    shell = tmp_path / "shell"
    (shell / "data").mkdir(parents=True)
    (shell / "data" / "api_token").write_text(OPERATOR_TOKEN + "\n")
    with running_console(tmp_path / "console") as console:
        script = readme_session().replace("localhost:8000", console.base_url.split("//")[1])
        outputs = []
        for _ in range(2):
            outputs.append(run_session(script, shell))
            time.sleep(1.1)  # the idempotency key carries the time to the second
    runs = []
    for out in outputs:
        lines = out.splitlines()
        mission = json.loads(lines[0])
        assert mission["name"] == "wall_b_row_3"
        assert len(mission["mission"]["waypoints"]) == 2
        assert re.fullmatch(r"plan [0-9a-f]{32}", lines[1])
        run_id = re.fullmatch(r"run ([0-9a-f]{32})", lines[2])
        assert run_id is not None, lines[2]
        runs.append(run_id.group(1))
        run = json.loads(lines[3])
        assert run["state"] == "completed" and run["run_id"] == runs[-1]
        report = json.loads(lines[4])
        assert report["n_captured"] == 2
        assert [d["label"] for d in report["defects"]] == ["crack", "bulge"]
        # Both coordinate forms on every defect: the plant's and the frame's.
        assert [(d["wall"], d["tube"]) for d in report["defects"]] == [("rear", 72), ("rear", 84)]
        assert [d["elevation_mm"] for d in report["defects"]] == [32_400.0, 32_550.0]
        assert [d["y_mm"] for d in report["defects"]] == [900.0, 1050.0]
    assert runs[0] != runs[1], "the second session got the first session's run back"
