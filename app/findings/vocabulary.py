"""The fixed words of a finding: damage kinds, the severity scale, and the text rules.

The codes are what the API, the database and the CSV carry; the words are what the page
and the PDF show. The order of ``SEVERITIES`` is the scale, mildest first.
"""

from __future__ import annotations

from typing import Literal, get_args

Kind = Literal[
    "crack",
    "pitting",
    "erosion",
    "corrosion",
    "deposit_or_scale",
    "bulge_or_swelling",
    "weld_defect",
    "no_defect_found",
    "other",
]
Severity = Literal["acceptable", "monitor", "repair_next_outage", "repair_now"]

KINDS: tuple[str, ...] = get_args(Kind)
SEVERITIES: tuple[str, ...] = get_args(Severity)
KIND_WORDS = {
    "crack": "crack",
    "pitting": "pitting",
    "erosion": "erosion",
    "corrosion": "corrosion",
    "deposit_or_scale": "deposit or scale",
    "bulge_or_swelling": "bulge or swelling",
    "weld_defect": "weld defect",
    "no_defect_found": "no defect found",
    "other": "other",
}
SEVERITY_WORDS = {
    "acceptable": "acceptable",
    "monitor": "monitor",
    "repair_next_outage": "repair at next outage",
    "repair_now": "repair now",
}
# The wall map's colours, mildest to worst (also the PDF's severity swatches).
SEVERITY_COLOURS = {
    "acceptable": "#2e7d32",
    "monitor": "#f9a825",
    "repair_next_outage": "#ef6c00",
    "repair_now": "#c62828",
}

NOTE_MAX = 2000  # characters: a paragraph, not a report
WORK_ORDER_MAX = 64  # SAP PM and Maximo order numbers are far shorter
MEASURED_SIZE_MAX_MM = 10_000.0


def plain_note(value: str) -> str:
    """A note is plain text: line breaks and tabs, no other control characters."""
    bad = sorted({f"U+{ord(ch):04X}" for ch in value if not ch.isprintable() and ch not in "\n\t"})
    if bad:
        raise ValueError(f"must be plain text: control characters {', '.join(bad)} are refused")
    return value


def work_order_text(value: str) -> str:
    """A work order: 1 to 64 printable characters, not blank, no control characters."""
    if not value.strip():
        raise ValueError("must not be blank")
    bad = sorted({f"U+{ord(ch):04X}" for ch in value if not ch.isprintable()})
    if bad:
        raise ValueError(f"must not contain control characters ({', '.join(bad)})")
    if len(value) > WORK_ORDER_MAX:
        raise ValueError(f"must be at most {WORK_ORDER_MAX} characters, not {len(value)}")
    return value
