"""The plan cache is bounded by the bytes of its plans; a plan that alone would not fit is
refused in words before it is planned (seven 183-byte requests once took 2.6 GB)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.plans import PlanService
from app.plans.service import plan_nbytes
from app.settings import Settings
from cdpr_core import PLAN_BYTES_PER_SAMPLE, Mission, PlanTooLargeError, RobotConfig
from tests.app.api.conftest import OPERATOR
from tests.conftest import MISSIONS

ROBOT = RobotConfig.load(MISSIONS / "robot.json")


def walk(length_mm: float, dwell_s: float = 0.5, name: str = "walk") -> Mission:
    return Mission.model_validate(
        {
            "name": name,
            "waypoints": [
                {"x_mm": 400, "y_mm": 900, "dwell_s": dwell_s},
                {"x_mm": 400 + length_mm, "y_mm": 900, "dwell_s": dwell_s},
            ],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 200.0, "a_max_mm_s2": 400.0},
        }
    )


def test_the_cache_never_holds_more_bytes_than_its_bound() -> None:
    one = plan_nbytes(PlanService(ROBOT).plan(walk(1000)))
    service = PlanService(ROBOT, cache_size=100, cache_bytes=int(3.5 * one))
    for i in range(20):  # twenty plans of about the same size, each a different mission
        service.plan(walk(1000 - i))
        assert service.cached_bytes <= service.max_bytes
    assert 2 <= len(service._cache) <= 3
    assert service.cached_bytes == sum(plan_nbytes(p) for p in service._cache.values())


def test_a_plan_that_alone_would_not_fit_is_refused_with_its_size() -> None:
    service = PlanService(ROBOT, cache_bytes=2_000_000)  # about 10,800 samples
    with pytest.raises(PlanTooLargeError) as caught:
        service.plan(walk(1200, dwell_s=30))  # about 67 s at 1 kHz
    message = str(caught.value)
    limit = 2_000_000 // PLAN_BYTES_PER_SAMPLE
    assert f"a plan holds at most {limit:,} samples here (about 2.0 MB" in message
    assert "samples (about 12 MB" in message  # what this mission would need
    assert "split the mission" in message
    assert service.cached_bytes == 0


def test_the_api_refuses_an_oversized_plan_with_422_in_words(settings: Settings) -> None:
    settings = settings.model_copy(update={"plan_cache_bytes": 10_000_000, "plan_workers": 1})
    huge = walk(1200, dwell_s=60).model_dump(mode="json")
    with TestClient(create_app(settings)) as client:
        answer = client.post("/api/v1/plans", json={"mission": huge}, headers=OPERATOR)
        assert answer.status_code == 422, answer.text
        assert answer.headers["content-type"].startswith("application/problem+json")
        body = answer.json()
        assert "the mission would need" in body["detail"]
        assert "at most 54,347 samples here (about 10 MB" in body["detail"]
        fits = client.post(
            "/api/v1/plans", json={"mission": walk(500).model_dump(mode="json")}, headers=OPERATOR
        )
        assert fits.status_code == 201, fits.text
