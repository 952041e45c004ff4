"""Wire models of the findings API (kept beside the findings, not in app/api/schemas.py)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.findings.vocabulary import (
    MEASURED_SIZE_MAX_MM,
    NOTE_MAX,
    NOTE_PATTERN,
    Kind,
    Severity,
    plain_note,
)

FINDING_EXAMPLE: dict[str, Any] = {
    "kind": "pitting",
    "severity": "monitor",
    "note": "Cluster of pits on the crown, largest about 2 mm across.",
    "measured_size_mm": 2.0,
}


class FindingIn(BaseModel):
    """What the inspector saw at one defect."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [FINDING_EXAMPLE]})

    kind: Kind = Field(description="Damage mechanism, from the fixed list")
    severity: Severity = Field(
        description="Severity class, mildest first: acceptable, monitor, "
        "repair_next_outage, repair_now"
    )
    note: str = Field(
        "",
        max_length=NOTE_MAX,
        json_schema_extra={"pattern": NOTE_PATTERN},  # checked by _plain, with words
        description=f"Plain text, at most {NOTE_MAX} "
        "characters (line breaks and tabs allowed, no other control characters)",
    )
    measured_size_mm: float | None = Field(
        None, gt=0, le=MEASURED_SIZE_MAX_MM, description="Size of the defect, if measured, mm"
    )

    @field_validator("note")
    @classmethod
    def _plain(cls, value: str) -> str:
        return plain_note(value)


class FindingOut(BaseModel):
    """A stored finding with where and when it was found (its ETag is also a header)."""

    model_config = ConfigDict(extra="ignore")

    run_id: str
    waypoint: int = Field(description="The waypoint's index, as in the report")
    kind: Kind
    severity: Severity
    note: str
    measured_size_mm: float | None = Field(None, description="mm")
    mission_name: str
    work_order: str | None = None
    label: str | None = None
    wall: str | None = None
    tube: int | None = None
    across_mm: float | None = Field(None, description="From the tube's axis, mm")
    elevation_mm: float | None = Field(None, description="Plant datum, mm")
    inspected_at: str = Field(description="When the camera captured the defect, ISO 8601 UTC")
    capture_url: str | None = Field(None, description="The capture image, when there is one")
    created_at: str
    created_by: str = Field(description="Name of the token that wrote it first")
    updated_at: str
    updated_by: str = Field(description="Name of the token that wrote it last")
    etag: str = Field(description="Send it in If-Match to change the finding")


class FindingPage(BaseModel):
    """A page of findings, newest inspection first."""

    findings: list[FindingOut]
    limit: int
    offset: int
    next_offset: int | None = Field(description="offset of the next page; null after the last")


class AuditEntry(BaseModel):
    """One change of a finding."""

    seq: int
    at: str
    who: str
    old: dict[str, Any] | None = Field(description="The value before (null: the first write)")
    new: dict[str, Any]


class FindingHistory(BaseModel):
    run_id: str
    waypoint: int
    changes: list[AuditEntry] = Field(description="Oldest first")
