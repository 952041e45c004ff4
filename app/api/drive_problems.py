"""How the drive's refusals (``app.drive.errors``) answer over HTTP (the handler is in problems).

Each is a 409 (the request was well formed, the drive's state, its bus or the kind of drive
refuses it), but a lost drive link: 503, it is restarting. The words and the fields
(``drive_state``, ``abort_code``, ``node_id``) go into the problem as they are.
"""

from __future__ import annotations

from app.drive.errors import (
    DriveBusError,
    DriveError,
    DriveLinkLostError,
    DriveStateError,
    FaultInjectionUnsupportedError,
)

# (status, title) per error class; a subclass not listed answers as its nearest base.
DRIVE_PROBLEMS: dict[type[DriveError], tuple[int, str]] = {
    DriveError: (409, "Conflict"),
    DriveStateError: (409, "Conflict"),
    DriveBusError: (409, "Refused by the drive"),
    FaultInjectionUnsupportedError: (409, "Fault injection not available on this drive"),
    DriveLinkLostError: (503, "Drive link restarting"),
}


def drive_status_of(exc: DriveError) -> tuple[int, str]:
    for cls in type(exc).__mro__:
        if cls in DRIVE_PROBLEMS:
            return DRIVE_PROBLEMS[cls]
    return DRIVE_PROBLEMS[DriveError]
