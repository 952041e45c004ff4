"""A run's captures over REST, through a real uvicorn: metadata, PNG, ETag and 304,
thumbnails, bounds, a deleted file, path parameters that cannot reach the file system."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from app.camera import decode_png
from app.main import create_app
from app.settings import Settings

from .conftest import OPERATOR, VIEWER, serving

MISSION = {
    "name": "two tubes",
    "waypoints": [
        {"x_mm": 1000, "y_mm": 1000},
        {"x_mm": 1400, "y_mm": 900, "dwell_s": 0.2, "label": "tube 14"},
        {"x_mm": 900, "y_mm": 700, "dwell_s": 0.2, "label": "tube 7"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
}


@pytest.fixture(scope="module")
def finished_run(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[httpx.Client, str, Path]]:
    """A console under uvicorn with one completed run whose captures are all stored."""
    root = tmp_path_factory.mktemp("captures")
    missions = root / "missions"
    missions.mkdir()
    settings = Settings(
        data_dir=root / "data",
        missions_dir=missions,
        api_tokens={"op-token": "operator", "view-token": "viewer"},
        clock="simulated",
        enable_scene=False,
    )
    with (
        serving(create_app(settings)) as port,
        httpx.Client(base_url=f"http://127.0.0.1:{port}/api/v1", timeout=30) as http,
    ):
        for action in ("enable", "home"):
            assert http.post(f"/drive/{action}", headers=OPERATOR).status_code == 200
        plan = http.post("/plans", json={"mission": MISSION}, headers=OPERATOR).json()
        run = http.post("/runs", json={"plan_id": plan["plan_id"]}, headers=OPERATOR).json()
        run_id = run["run_id"]
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            captures = http.get(f"/runs/{run_id}/captures", headers=VIEWER).json()["captures"]
            if len(captures) == 2 and all(c["state"] == "stored" for c in captures):
                break
            time.sleep(0.1)
        else:
            raise AssertionError(f"the captures were not stored: {captures}")
        yield http, run_id, settings.data_dir


def test_the_list_has_the_metadata(finished_run: tuple[httpx.Client, str, Path]) -> None:
    http, run_id, _ = finished_run
    r = http.get(f"/runs/{run_id}/captures", headers=VIEWER)
    assert r.status_code == 200
    first, second = r.json()["captures"]
    assert (first["waypoint"], first["label"], second["label"]) == (1, "tube 14", "tube 7")
    for key in (
        "pose_mm", "estimate_mm", "position_error_mm", "position_error_xy_mm",
        "footprint_frame_mm", "tubes", "elevation_mm", "exposure_ms", "blur_px",
        "sharpness", "sharp", "max_blur_px", "image_present", "url", "place", "target_px",
        "tube_axes_px",
    ):  # fmt: skip
        assert key in first, key
    assert first["sharp"] and first["image_present"] and first["exposure_ms"] == 5.0
    assert first["url"] == f"/api/v1/runs/{run_id}/captures/1"
    report = http.get(f"/runs/{run_id}/report", headers=VIEWER).json()
    assert report["defects"][0]["capture"]["url"] == first["url"]


def test_the_png_with_etag_cache_and_304(finished_run: tuple[httpx.Client, str, Path]) -> None:
    http, run_id, _ = finished_run
    r = http.get(f"/runs/{run_id}/captures/1", headers=VIEWER)
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert decode_png(r.content).shape == (960, 1280)
    etag = r.headers["etag"]
    assert "max-age" in r.headers["cache-control"]
    again = http.get(f"/runs/{run_id}/captures/1", headers={**VIEWER, "If-None-Match": etag})
    assert again.status_code == 304 and again.content == b""
    thumb = http.get(f"/runs/{run_id}/captures/1", params={"width": 320}, headers=VIEWER)
    assert thumb.status_code == 200 and decode_png(thumb.content).shape == (240, 320)
    assert thumb.headers["etag"] != etag
    assert http.get(f"/runs/{run_id}/captures/1").status_code == 401  # auth as other routes


@pytest.mark.parametrize(
    ("path", "params", "status", "words"),
    [
        ("/captures/1", {"width": 2000}, 422, "wider than the picture"),
        ("/captures/1", {"width": 4}, 422, "width"),
        ("/captures/1", {"width": "abc"}, 422, "width"),
        ("/captures/-1", {}, 422, "waypoint"),
        ("/captures/..%2F..%2Fapi_token", {}, 404, ""),
        ("/captures/1%2F..%2F..", {}, 404, ""),
        ("/captures/abc", {}, 422, "waypoint"),
        ("/captures/0", {}, 404, "no capture at waypoint 0"),
    ],
)
def test_bad_capture_addresses_are_refused_in_words(
    finished_run: tuple[httpx.Client, str, Path],
    path: str,
    params: dict[str, Any],
    status: int,
    words: str,
) -> None:
    http, run_id, _ = finished_run
    r = http.get(f"/runs/{run_id}{path}", params=params, headers=VIEWER)
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    assert words in r.text


def test_an_unknown_run_is_a_404(finished_run: tuple[httpx.Client, str, Path]) -> None:
    http, _, _ = finished_run
    r = http.get("/runs/nope/captures/1", headers=VIEWER)
    assert r.status_code == 404 and "no run" in r.json()["detail"]


def test_a_deleted_picture_is_a_404_in_words(finished_run: tuple[httpx.Client, str, Path]) -> None:
    http, run_id, data_dir = finished_run
    second = http.get(f"/runs/{run_id}/captures", headers=VIEWER).json()["captures"][1]
    (data_dir / "captures" / second["image"][:2] / f"{second['image']}.png").unlink()
    r = http.get(f"/runs/{run_id}/captures/2", headers=VIEWER)
    assert r.status_code == 404
    assert r.headers["content-type"].startswith("application/problem+json")
    assert "missing" in r.json()["detail"] and "deleted" in r.json()["detail"]
    listed = http.get(f"/runs/{run_id}/captures", headers=VIEWER).json()["captures"][1]
    assert not listed["image_present"] and "missing" in listed["image_note"]
    report = http.get(f"/runs/{run_id}/report", headers=VIEWER).json()
    assert report["defects"][1]["capture"]["image_present"] is False
