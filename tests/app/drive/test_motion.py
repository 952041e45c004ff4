"""Every drive says where its reference came from as a ``Motion`` member, never a bare string."""

from __future__ import annotations

import json

import numpy as np

from app.drive import Motion, SimulatedDrive
from app.drive.canopen.object_dictionary import MOTIONS
from cdpr_core import RobotConfig

from .conftest import line_plan, run, stack


def _motions(traces: list) -> set[Motion]:
    values = stack(traces, "motion")
    assert all(type(v) is Motion for v in values.tolist())  # members, not look-alike strings
    return set(values.tolist())


def test_the_simulator_reports_each_motion_as_a_member(
    drive: SimulatedDrive, robot: RobotConfig
) -> None:
    assert drive.telemetry().motion is Motion.HOLD
    plan = line_plan(robot, (1000.0, 1000.0), (1600.0, 1000.0))
    drive.stream_setpoints(plan.setpoints_mm[:1500])
    assert _motions(run(drive, 1000)) == {Motion.STREAM}
    assert drive.telemetry().motion is Motion.STREAM
    assert Motion.EXTRAPOLATE in _motions(run(drive, 600))  # the buffer ran dry, stream open
    drive.halt()
    assert drive.telemetry().motion is Motion.RAMP
    assert Motion.HOLD in _motions(run(drive, 2000))
    drive.disable()
    assert drive.telemetry().motion is Motion.BRAKE
    assert _motions(run(drive, 10)) == {Motion.BRAKE}


def test_the_telemetry_json_carries_the_motion_as_its_plain_word(drive: SimulatedDrive) -> None:
    data = drive.telemetry().to_dict()
    assert data["motion"] == "hold" and type(data["motion"]) is str
    assert json.loads(json.dumps(data))["motion"] == "hold"


def test_the_canopen_reference_source_object_encodes_every_motion_once() -> None:
    # 0x2011 carries the index: hold 0 .. brake 4, as the twin writes and the master reads.
    assert MOTIONS == (Motion.HOLD, Motion.STREAM, Motion.EXTRAPOLATE, Motion.RAMP, Motion.BRAKE)
    assert sorted(MOTIONS) == sorted(Motion)
    assert np.unique(np.array(MOTIONS, dtype=object)).size == len(Motion)


def test_the_trace_keeps_the_drive_state_as_a_member(drive: SimulatedDrive) -> None:
    states = stack(run(drive, 10), "state").tolist()
    assert {type(s).__name__ for s in states} == {"DriveState"}
