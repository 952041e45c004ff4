"""The scene with the plant's addressing, taken in a real browser, into docs/screenshots/.

    .venv/bin/python bench/screenshot_plant.py [--out docs/screenshots]

Starts the console on temporary folders and free loopback ports, stores and opens a
mission written in tube + elevation form, clicks a defect on a fin, and saves
``17_plant_wall.png``: the wall with its tube numbers (every fifth at this view), the
elevation scale in metres, the station's outline and name, the waypoint list with tube
and EL beside x/y, and the click's address in the message line. Asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.screenshots import Shooter, choose  # noqa: E402
from tests.e2e.harness import SceneClient, launch_client, running_console, wait_for  # noqa: E402

TUBE_MISSION = {
    "name": "rear_wall_survey",
    "waypoints": [
        {"tube": 70, "elevation_mm": 32_300, "dwell_s": 1.0, "label": "tube 70 crack"},
        {"tube": 76, "elevation_mm": 32_650, "dwell_s": 1.0, "label": "tube 76 bulge"},
        {"tube": 84, "elevation_mm": 32_200, "dwell_s": 1.0, "label": "tube 84 pit"},
    ],
    "profile": {"kind": "trapezoid", "v_max_mm_s": 200.0, "a_max_mm_s2": 200.0},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "screenshots")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    from playwright.sync_api import sync_playwright

    with (
        tempfile.TemporaryDirectory() as tmp,
        running_console(Path(tmp)) as console,
        sync_playwright() as playwright,
    ):
        console.api("POST", "/api/v1/missions", TUBE_MISSION)
        client = SceneClient(console, launch_client(playwright, Path(tmp) / "profile"))
        client.wait_ready()
        shoot = Shooter(client, args.out)
        shoot.close_notices()
        client.tab("Missions")
        client.button("Refresh lists").click()
        time.sleep(1.0)
        choose(client, "Saved missions", TUBE_MISSION["name"])
        client.button("Open").click()
        client.tab("Plan")
        wait_for("the mission", lambda: len(console.scene_state()["draft"]["waypoints"]) == 3)
        client.click_wall(1647.7, 1014.0)  # between tubes 87 and 88: on the fin
        wait_for("the click's words", lambda: console.scene_state()["message"])
        shoot.shot("17_plant_wall", settle_s=2.5)
        client.close()


if __name__ == "__main__":
    main()
