"""Why the CANopen link refuses to start: bad settings or a bad EDS file, in words."""

from __future__ import annotations


class CanopenConfigError(ValueError):
    """A setting or the object dictionary cannot work; the message says which and why."""
