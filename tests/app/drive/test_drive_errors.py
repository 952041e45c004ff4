"""The drive's refusals are its own errors, in words with their fields, and they pickle whole
(the drive link process will hand them back over a pipe)."""

from __future__ import annotations

import pickle

import pytest

from app.drive import SimulatedDrive
from app.drive.errors import (
    DriveBusError,
    DriveError,
    DriveStateError,
    FaultInjectionUnsupportedError,
)
from app.errors import AppError
from cdpr_core import RobotConfig


def test_a_state_refusal_is_a_drive_error_that_knows_no_http(robot: RobotConfig) -> None:
    drive = SimulatedDrive(robot)
    with pytest.raises(DriveStateError, match="enable it before homing") as refused:
        drive.home()
    assert refused.value.fields == {"drive_state": "switch_on_disabled"}
    assert not isinstance(refused.value, AppError)  # no status code in app/drive
    assert not hasattr(refused.value, "status")


@pytest.mark.parametrize(
    "error",
    [
        DriveStateError("the drive is fault: reset it", drive_state="fault"),
        DriveBusError("node 2 refused it: SDO abort", abort_code="0x08000022", node_id=2),
        FaultInjectionUnsupportedError("no simulator behind this drive", backend="canopen"),
    ],
)
def test_drive_errors_pickle_with_their_words_and_fields(error: DriveError) -> None:
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error)
    assert (back.detail, back.fields, str(back)) == (error.detail, error.fields, str(error))
