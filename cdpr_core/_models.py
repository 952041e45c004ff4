"""The rules every file model shares (robot, mission, plant, camera, ground truth)."""

from __future__ import annotations

from pydantic import ConfigDict

# Strict types, no unknown fields, immutable, no NaN or infinity: a file is refused with
# the field named rather than coerced.
STRICT = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


def printable_text(value: str) -> str:
    """A name or label: not blank, no control characters."""
    if not value.strip():
        raise ValueError("must not be blank")
    if any(not ch.isprintable() for ch in value):
        raise ValueError("must not contain control characters")
    return value
