"""Over real HTTP: a planning worker killed while it hands a plan over is a 503 in words,
and the console plans the next mission (before issue 19 that plan, and every later one,
was never answered, and SIGTERM of the console hung)."""

from __future__ import annotations

import os
import signal
import threading
import time

import httpx

from app.main import create_app
from app.plans import PlanWorkers
from app.settings import Settings
from tests.app.api.conftest import OPERATOR, serving
from tests.app.plans.test_workers import grid
from tests.conftest import MISSIONS

PAPER = (MISSIONS / "paper_example.json").read_text()


def test_a_worker_killed_mid_handover_is_a_503_in_words_and_the_next_plan_is_planned(
    settings: Settings,
) -> None:
    app = create_app(settings.model_copy(update={"plan_workers": 1}))
    with (
        serving(app, log_level="warning") as port,
        httpx.Client(
            base_url=f"http://127.0.0.1:{port}/api/v1", headers=OPERATOR, timeout=60
        ) as client,
    ):
        first = client.post("/plans", json={"mission_name": "paper_example"})
        assert first.status_code == 201, first.text
        workers: PlanWorkers = app.state.services.plans.workers
        (worker,) = [w.process for w in workers._all if w.process is not None]
        workers.hold_result_s = 60.0  # the worker waits between its result file and reply
        answers: list[httpx.Response] = []
        mission = grid(300).model_dump(mode="json")
        request = threading.Thread(
            target=lambda: answers.append(client.post("/plans", json={"mission": mission}))
        )
        request.start()
        deadline = time.monotonic() + 60
        while not any(workers.folder().glob("*.plan")):
            assert time.monotonic() < deadline, "the worker never wrote its result"
            time.sleep(0.005)
        os.kill(worker.pid or 0, signal.SIGKILL)
        request.join(timeout=60)  # a guard against a hang, not a speed figure
        assert answers, "the plan request was never answered"
        (stopped,) = answers
        assert stopped.status_code == 503
        assert stopped.headers["content-type"].startswith("application/problem+json")
        assert "stopped while planning this mission" in stopped.json()["detail"]
        assert "try again" in stopped.json()["detail"]
        workers.hold_result_s = 0.0
        again = client.post("/plans", json={"mission": mission})
        assert again.status_code == 201, again.text
        assert list(workers.folder().iterdir()) == []
