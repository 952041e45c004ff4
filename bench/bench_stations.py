"""Station proposals for a whole wall: count beside the lower bound, and the time taken.

Run: ``.venv/bin/python bench/bench_stations.py``. Random defects (seed 1) on the default
plant's rear wall (157 tubes, EL 8..48 m) with the default robot; tubes 1..157, uniform
elevations. The first call builds the frame's feasible map (kept for the next calls).
Defects no station reaches are those within the keep-out band of the wall's edges.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from cdpr_core import Plant, RobotConfig, propose_stations

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    robot = RobotConfig.load(ROOT / "missions" / "robot.json")
    plant = Plant.load(ROOT / "missions" / "plant.json", robot)
    wall = plant.wall("rear")
    rng = np.random.default_rng(1)
    print("| defects | stations | lower bound | unreached | time, s |")
    print("|---:|---:|---:|---:|---:|")
    for count in (10, 50, 200, 500, 2000):
        tubes = rng.integers(wall.first_tube_number, wall.last_tube_number + 1, count)
        elevations = rng.uniform(wall.elevation_bottom_mm, wall.elevation_top_mm, count)
        start = time.perf_counter()
        proposal = propose_stations(plant, robot, "rear", tubes, elevations)
        elapsed = time.perf_counter() - start
        print(
            f"| {count} | {proposal.count} | {proposal.lower_bound} | "
            f"{len(proposal.unreached)} | {elapsed:.2f} |"
        )


if __name__ == "__main__":
    main()
