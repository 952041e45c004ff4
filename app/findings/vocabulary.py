"""The fixed words of a finding: damage kinds, the severity scale, and the text rules.

The codes are what the API, the database and the CSV carry; the words are what the page
and the PDF show. The order of ``SEVERITIES`` is the scale, mildest first.
"""

from __future__ import annotations

import re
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

# The text rules as JSON Schema patterns, so the schema says exactly what is refused (the
# same regex is the check here and in the schema; Rust, Python and ECMA read it alike).
# Refused: C0 and C1 control characters, DEL, and the invisible format characters that
# can disguise text (zero-width ones, bidirectional overrides, line and paragraph
# separators, the byte-order mark). A note may hold tabs and line breaks.
_INVISIBLE = r"\u200b-\u200f\u2028-\u202e\u2060-\u206f\ufeff"
_TEXT = rf"[^\x00-\x1f\x7f-\x9f{_INVISIBLE}]"
# A work order: such characters, at least one of them not a space.
WORK_ORDER_PATTERN = rf"^{_TEXT}*[^\x00-\x20\x7f-\x9f{_INVISIBLE}]{_TEXT}*$"
NOTE_PATTERN = rf"^[^\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f{_INVISIBLE}]*$"
WORK_ORDER_RULE = (
    f"a work order is 1 to {WORK_ORDER_MAX} characters, not only spaces, without control "
    "or invisible formatting characters"
)
NOTE_RULE = (
    "a note is plain text: tabs and line breaks, no other control or invisible formatting "
    "characters"
)
_WORK_ORDER = re.compile(WORK_ORDER_PATTERN)
_NOTE = re.compile(NOTE_PATTERN)


def _bad(value: str, rule: re.Pattern[str]) -> str:
    bad = sorted({f"U+{ord(ch):04X}" for ch in value if not rule.fullmatch(ch) and ch != " "})
    return ", ".join(bad)


def plain_note(value: str) -> str:
    """A note is plain text: tabs and line breaks, no other control characters."""
    if not _NOTE.fullmatch(value):
        raise ValueError(f"must be plain text: {_bad(value, _NOTE)} refused ({NOTE_RULE})")
    return value


def work_order_text(value: str) -> str:
    """A work order: 1 to 64 characters, not blank, no control characters."""
    if len(value) > WORK_ORDER_MAX:
        raise ValueError(f"must be at most {WORK_ORDER_MAX} characters, not {len(value)}")
    if not _WORK_ORDER.fullmatch(value):
        found = _bad(value, _WORK_ORDER)
        words = f"must not contain control characters ({found})" if found else "must not be blank"
        raise ValueError(f"{words}: {WORK_ORDER_RULE}")
    return value
