"""Saved missions are user data under the data folder; the examples shipped in missions/
are listed beside them read-only, and a CDPR_MISSIONS_DIR of one's own still works."""

from __future__ import annotations

import subprocess
from pathlib import Path

from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import EXAMPLES_DIR, Settings

from .conftest import OPERATOR, VIEWER

MISSION = {
    "name": "wall_b_row_3",
    "waypoints": [{"x_mm": 400, "y_mm": 900, "dwell_s": 2}],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 400},
}


def _tracked_examples() -> bytes:
    return subprocess.run(
        ["git", "-C", str(EXAMPLES_DIR), "status", "--porcelain", "."],
        capture_output=True,
        check=True,
    ).stdout


def test_a_saved_mission_lands_under_the_data_folder_and_examples_are_read_only(
    tmp_path: Path,
) -> None:
    settings = Settings(
        data_dir=tmp_path / "data",
        api_tokens={"op-token": "operator", "view-token": "viewer"},
        clock="simulated",
        enable_scene=False,
    )
    assert settings.robot_path == EXAMPLES_DIR / "robot.json"
    before = _tracked_examples()
    with TestClient(create_app(settings)) as client:
        listing = client.get("/api/v1/missions", headers=VIEWER).json()["missions"]
        example = next(m for m in listing if m["name"] == "paper_example")
        assert example["read_only"] is True and example["mission"] is not None
        assert client.post("/api/v1/missions", json=MISSION, headers=OPERATOR).status_code == 201
        assert (tmp_path / "data" / "missions" / "wall_b_row_3.json").is_file()
        assert not (EXAMPLES_DIR / "wall_b_row_3.json").exists()
        mine = client.get("/api/v1/missions/wall_b_row_3", headers=VIEWER).json()
        assert mine["read_only"] is False

        got = client.get("/api/v1/missions/paper_example", headers=VIEWER)
        version = got.headers["etag"]
        body = {**got.json()["mission"], "name": "paper_example"}
        for refused in (
            client.put(
                "/api/v1/missions/paper_example",
                json=body,
                headers={**OPERATOR, "If-Match": version},
            ),
            client.delete(
                "/api/v1/missions/paper_example", headers={**OPERATOR, "If-Match": version}
            ),
            client.post("/api/v1/missions", json=body, headers=OPERATOR),
        ):
            assert refused.status_code == 409
            assert "example shipped with the console" in refused.json()["detail"]
    assert _tracked_examples() == before  # the git-tracked folder did not change


def test_a_missions_folder_of_ones_own_keeps_working(
    client: TestClient, settings: Settings
) -> None:
    assert settings.missions_dir is not None
    assert settings.robot_path == settings.missions_dir / "robot.json"
    assert client.post("/api/v1/missions", json=MISSION, headers=OPERATOR).status_code == 201
    assert (settings.missions_dir / "wall_b_row_3.json").is_file()
    # Its own paper_example hides the shipped one, and is the user's to change.
    own = client.get("/api/v1/missions/paper_example", headers=VIEWER).json()
    assert own["read_only"] is False


def test_the_rest_examples_are_the_shipped_paper_example(client: TestClient) -> None:
    """One paper example: the OpenAPI document shows the file the console ships."""
    from cdpr_core.mission import PAPER_EXAMPLE, PAPER_EXAMPLE_PATH

    assert PAPER_EXAMPLE_PATH == EXAMPLES_DIR / "paper_example.json"
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    assert schemas["PlanRequest"]["examples"] == [{"mission": PAPER_EXAMPLE}]
