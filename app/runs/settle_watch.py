"""When to open a dwell's exposure: the first still cycle after arrival, or the timeout.

The dispatcher tells the camera (app/runs/captures.py) when the platform arrives at a
defect; from then on a ``SettleWatch`` collects the string pots' positions (the sensed
pose the drive reports, ``DriveTrace.position_mm``) sync by sync, and asks the settle gate
(app/runs/settle_gate.py) over its history whether a picture taken now would be sharp.
The exposure opens at the gate's first "sharp"; ``settle_s`` is arrival to that cycle.

**Timeout**: the dwell's last exposure, ``arrival + dwell_s - exposure_s`` (the picture
must be taken while the plan still holds the platform there; the plan is not stretched).
A platform not still by then is photographed at the timeout and the capture is flagged
``settled: false`` with the gate's words (how much it still moved).

**Which measurement**: the string pots, when one step of their resolution (or noise) is
at most half the blur limit in the camera's pixels; otherwise they cannot tell a sharp
picture from a blurred one, and the watch waits the plan's predicted ``settle_s``
(cdpr_core/settle.py) instead (``settle_source: "model"``). A sensor reading with no pose
(NaN: a sensor fault) also falls back to the model for that capture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.drive.protocol import DriveTrace
from app.runs.settle_gate import first_sharp_s, settle_gate
from cdpr_core import CameraSpec, Plan

F64 = NDArray[np.float64]
# History the gate looks back over when the plan gives no mode for the stop (waypoint 0,
# or a rigid-limit robot): a 10 Hz mode's half period.
_DEFAULT_HALF_PERIOD_S = 0.05


def predicted_settle(plan: Plan, waypoint: int) -> dict[str, float | None]:
    """The plan's ``settle_s`` and lowest mode at ``waypoint``'s stop (the end of the
    segment arriving there; None for the first waypoint, where no segment arrives)."""
    prediction = plan.settle
    k = waypoint - 1
    if not 0 <= k < prediction.settle_s.size:
        return {"predicted_settle_s": None, "lowest_mode_hz": None}
    settle, mode = float(prediction.settle_s[k]), float(prediction.frequency_hz[k, 0])
    return {
        "predicted_settle_s": settle if math.isfinite(settle) else None,
        "lowest_mode_hz": mode if math.isfinite(mode) and mode > 0 else None,
    }


@dataclass(frozen=True)
class Opening:
    """Where the exposure opens (drive time, s), and the settle record of the capture."""

    t0_s: float
    settle: dict[str, Any]


@dataclass
class SettleWatch:
    """One defect's wait for a still platform (dispatcher thread only)."""

    run_id: str
    defect: dict[str, Any]
    camera: CameraSpec
    arrival_s: float
    use_model: bool
    t_parts: list[F64] = field(default_factory=list)
    p_parts: list[F64] = field(default_factory=list)
    last_t_s: float = -math.inf

    @property
    def timeout_s(self) -> float:
        dwell_s = float(self.defect["dwell_s"])
        return self.arrival_s + max(dwell_s - self.camera.exposure_s, 0.0)

    @property
    def history_s(self) -> float:
        """Half the stop's lowest period plus one exposure: one window alone may fall on a
        turning point of the sway (app/runs/settle_gate.py)."""
        mode = self.defect.get("lowest_mode_hz")
        half = _DEFAULT_HALF_PERIOD_S if not mode else 0.5 / float(mode)
        return half + self.camera.exposure_s

    def feed(self, trace: DriveTrace) -> Opening | None:
        """Take this sync's sensed poses; the opening once the gate or the timeout says."""
        half_cycle_s = 0.5 / trace.telemetry.control_rate_hz
        new = trace.t_s > max(self.last_t_s, self.arrival_s - half_cycle_s)
        if not new.any():
            return None
        t, p = trace.t_s[new], trace.position_mm[new]
        self._keep_recent(self.last_t_s)
        self.last_t_s = float(t[-1])
        if not np.isfinite(p).all():
            self.use_model = True  # a sensor without a pose: it cannot judge the sway
        if self.use_model:
            return self._by_model()
        self.t_parts.append(np.array(t, dtype=np.float64))
        self.p_parts.append(np.array(p, dtype=np.float64))
        t_all, p_all = np.concatenate(self.t_parts), np.concatenate(self.p_parts)
        if t_all.size >= 2:
            hit = first_sharp_s(t_all, p_all, self.camera, self.arrival_s, self.history_s)
            if hit is not None and hit <= self.timeout_s + half_cycle_s:
                return self._open(hit, True, "string pots", "still: the gate found it sharp")
        if self.last_t_s < self.timeout_s - half_cycle_s:
            return None
        return self._open(self.timeout_s, False, "string pots", self._still_moving(t_all, p_all))

    def _keep_recent(self, judged_to_s: float) -> None:
        """Drop history no later verdict can need: every time up to ``judged_to_s`` was
        judged already, and a verdict looks back ``history_s`` (plus a window's length for
        its first exposure). Bounds the work per sync over a long dwell in the realtime loop."""
        if not self.t_parts:
            return
        t_all, p_all = np.concatenate(self.t_parts), np.concatenate(self.p_parts)
        keep = t_all >= judged_to_s - self.history_s - 2 * self.camera.exposure_s
        self.t_parts, self.p_parts = [t_all[keep]], [p_all[keep]]

    def _by_model(self) -> Opening | None:
        predicted = self.defect.get("predicted_settle_s")
        wait_s = 0.0 if predicted is None else float(predicted)
        at = min(self.arrival_s + wait_s, self.timeout_s)
        if self.last_t_s < at:
            return None
        settled = self.arrival_s + wait_s <= self.timeout_s
        words = (
            f"the string pots cannot tell a {self.camera.max_blur_px:g} px blur: the plan's "
            f"predicted settle of {wait_s:.2f} s was waited"
        )
        if not settled:
            words += f", cut short at the dwell's last exposure ({at - self.arrival_s:.2f} s)"
        return self._open(at, settled, "model", words)

    def _still_moving(self, t_all: F64, p_all: F64) -> str:
        recent = t_all >= self.timeout_s - self.history_s
        try:
            verdict = settle_gate(t_all[recent], p_all[recent], self.camera)
            how = verdict.reason
        except ValueError:  # a dwell shorter than one exposure: nothing to judge
            how = "the dwell is shorter than the gate's history"
        return (
            f"not settled by the dwell's last exposure "
            f"({self.timeout_s - self.arrival_s:.2f} s after arrival): {how}; "
            "the picture may be blurred"
        )

    def _open(self, t0_s: float, settled: bool, source: str, words: str) -> Opening:
        return Opening(
            t0_s,
            {
                "settle_s": round(t0_s - self.arrival_s, 6),
                "settled": settled,
                "settle_source": source,
                "settle_note": words,
                "predicted_settle_s": self.defect.get("predicted_settle_s"),
            },
        )
