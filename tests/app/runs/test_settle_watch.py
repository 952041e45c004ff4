"""The settle watch on its own: when it opens the exposure, flags it, and what it keeps."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.drive import SimulatedDrive
from app.runs.settle_watch import SettleWatch
from cdpr_core import RobotConfig

DEFECT = {"waypoint": 1, "label": "weld", "dwell_s": 2.0, "lowest_mode_hz": 10.0}


def _traces(robot: RobotConfig, amplitude_mm: float, decay_per_s: float, n: int) -> list:
    """``n`` syncs of 100 cycles of a platform swaying at 10 Hz as the string pots read it."""
    drive = SimulatedDrive(robot)
    drive.enable()
    drive.home()
    out = []
    for _ in range(n):
        trace = drive.sync(100)
        t = trace.t_s
        sway = amplitude_mm * np.exp(-decay_per_s * t) * np.sin(2 * np.pi * 10.0 * t)
        pots = np.column_stack([1000.0 + sway, np.full(t.size, 1000.0)])
        out.append(replace(trace, position_mm=pots))
    return out


def test_a_platform_that_never_stills_is_taken_at_the_dwells_last_exposure_and_flagged(
    robot: RobotConfig,
) -> None:
    traces = _traces(robot, amplitude_mm=1.0, decay_per_s=0.0, n=30)
    watch = SettleWatch("r", DEFECT, robot.camera, float(traces[0].t_s[0]), use_model=False)
    opening = next(o for o in (watch.feed(trace) for trace in traces) if o is not None)
    assert opening.settle["settle_s"] == pytest.approx(2.0 - robot.camera.exposure_s)
    assert opening.settle["settled"] is False
    assert "not settled by the dwell's last exposure" in opening.settle["settle_note"]
    # 2 s seen at 1 kHz, about one history (55 ms), two exposures and a sync (100) kept:
    # the realtime loop's work per sync stays bounded however long the dwell.
    assert sum(part.size for part in watch.t_parts) <= 200


def test_a_decaying_sway_opens_the_window_once_the_gate_says_still(robot: RobotConfig) -> None:
    traces = _traces(robot, amplitude_mm=1.0, decay_per_s=4.0, n=30)
    watch = SettleWatch("r", DEFECT, robot.camera, float(traces[0].t_s[0]), use_model=False)
    opening = next(o for o in (watch.feed(trace) for trace in traces) if o is not None)
    # Speed amplitude 2 pi 10 Hz x 1 mm e^(-4 t); sharp when E x speed < max_blur_px x mm/px
    limit_mm_s = robot.camera.max_blur_px * robot.camera.mm_per_px / robot.camera.exposure_s
    expected_s = np.log(2 * np.pi * 10.0 / limit_mm_s) / 4.0
    assert opening.settle["settled"] is True
    assert opening.settle["settle_s"] == pytest.approx(expected_s, abs=0.1)
