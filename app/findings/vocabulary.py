"""The fixed words of a finding: damage kinds, the severity scale (the text rules are
cdpr_core/text_rules.py's).

The codes are what the API, the database and the CSV carry; the words are what the page
and the PDF show. The order of ``SEVERITIES`` is the scale, mildest first.
"""

from __future__ import annotations

from typing import Literal, get_args

from cdpr_core.text_rules import (  # one rule for files, API and findings
    NOTE_PATTERN,
    NOTE_RULE,
    WORK_ORDER_MAX,
    WORK_ORDER_PATTERN,
    WORK_ORDER_RULE,
    plain_note,
    work_order_text,
)

__all__ = [
    "NOTE_PATTERN",
    "NOTE_RULE",
    "WORK_ORDER_MAX",
    "WORK_ORDER_PATTERN",
    "WORK_ORDER_RULE",
    "plain_note",
    "work_order_text",
]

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
MEASURED_SIZE_MAX_MM = 10_000.0
