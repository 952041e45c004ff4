"""Why a drive refuses a command, in words and fields, with no HTTP in sight.

    DriveError                    base: ``detail`` in words, ``fields`` (drive_state, ...)
    ├── DriveStateError           the drive's state forbids the command: enable in fault,
    │                             home while moving, setpoints before homing
    ├── DriveBusError             a node on the bus refused a write (the SDO abort code in
    │                             words, ``abort_code``, ``node_id``) or did not answer
    ├── FaultInjectionUnsupportedError this drive has nothing to inject faults into (a real one)
    └── DriveLinkLostError        the drive link process died or stopped answering; it is
                                  being restarted (app/link/remote.py)

The API maps them to problem+json (``app/api/drive_problems.py``: 409, the request is
fine, the drive's state or its bus refuses it; 503 while the link restarts). A setting
that cannot work is refused at start, before the bus is touched:
``app.drive.canopen.errors.CanopenConfigError``.

They pickle with their fields, so the drive link process can hand one back as it is.
"""

from __future__ import annotations

from typing import Any

FieldValue = str | int | float | None


def _rebuild(cls: type[DriveError], detail: str, fields: dict[str, FieldValue]) -> DriveError:
    return cls(detail, **fields)


class DriveError(Exception):
    def __init__(self, detail: str, **fields: FieldValue) -> None:
        super().__init__(detail)
        self.detail = detail
        self.fields: dict[str, FieldValue] = dict(fields)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (type(self), self.detail, self.fields))


class DriveStateError(DriveError):
    """The drive's state forbids the command (CiA 402 transitions, homing, streaming)."""


class DriveBusError(DriveError):
    """A node on the fieldbus refused a command or did not answer it."""


class FaultInjectionUnsupportedError(DriveError):
    """Fault injection was asked of a drive that has nothing to inject faults into."""


class DriveLinkLostError(DriveError):
    """The drive link process died (or hung) and is being restarted: try again shortly."""
