"""Values JSON can carry: NaN and infinity become null.

A violation at a singular pose (the platform on an anchor) has NaN speeds and tensions;
its problem response and its run record must still be written.
"""

from __future__ import annotations

import math
from typing import Any


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float, in any nesting of dicts, lists and tuples,
    replaced by None (tuples become lists, as JSON has no tuples)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value
