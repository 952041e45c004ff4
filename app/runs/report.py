"""The inspection report of a run: per defect, where the camera was when it captured."""

from __future__ import annotations

import math
from typing import Any

from app.runs.models import RunInfo

# Where each defect is, in frame x/y and in the plant's words.
DEFECT_ADDRESS_KEYS = ("x_mm", "y_mm", "wall", "tube", "across_mm", "elevation_mm")


def build_report(
    info: RunInfo,
    record: dict[str, Any],
    events: list[dict[str, Any]],
    telemetry: list[dict[str, Any]],
    pictures: dict[int, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Per defect (a waypoint with a dwell): target, reached position, error, arrival time
    (``t_s``, ``captured_at``), ``settle_s`` from arrival to the picture and ``settled``;
    a defect the run never reached is listed as missed. ``capture``: the camera's picture
    there (app/runs/captures.py: url, sharp, blur_px, sharpness, image_present, ...), or
    None when the camera took none (off, or the run never got there)."""
    captures = {e["data"]["waypoint"]: e for e in events if e["kind"] == "capture"}
    defects = []
    for defect in record["defects"]:
        event = captures.get(defect["waypoint"])
        entry = {
            "waypoint": defect["waypoint"],
            "label": defect["label"],
            "target_mm": defect["target_mm"],
            # Both forms (issue 11); a run recorded before them has None here.
            **{key: defect.get(key) for key in DEFECT_ADDRESS_KEYS},
            "dwell_s": defect["dwell_s"],
            "status": "missed",
            "reached_mm": None,
            "error_mm": None,
            "captured_at": None,
            "t_s": None,
            "capture": (pictures or {}).get(defect["waypoint"]),
        }
        # Arrival to the picture (app/runs/settle_watch.py); None without a camera.
        entry["settle_s"] = (entry["capture"] or {}).get("settle_s")
        entry["settled"] = (entry["capture"] or {}).get("settled")
        if event is not None:
            data = event["data"]
            # The event is the arrival; with the camera on, a picture that failed (the run
            # ended while the platform settled) captured nothing.
            failed = (entry["capture"] or {}).get("state") == "failed"
            entry.update(
                status="no picture"
                if failed
                else "captured"
                if data["measured_mm"] is not None
                else "no position",
                reached_mm=data["measured_mm"],
                error_mm=data["error_mm"],
                captured_at=event["at"],
                t_s=data["t_s"],
            )
        defects.append(entry)
    errors = [d["error_mm"] for d in defects if d["error_mm"] is not None]
    path_errors = [
        math.hypot(row["x_mm"] - row["target_x_mm"], row["y_mm"] - row["target_y_mm"])
        for row in telemetry
        if row["phase"] == "mission" and row["x_mm"] is not None and row["target_x_mm"] is not None
    ]
    return {
        "run": info.to_dict(),
        "plan_id": info.plan_id,
        "mission_name": info.mission_name,
        "duration_planned_s": record["plan_summary"].get("duration_s"),
        # Where the frame stood for this run (its plan's station; None: planned before
        # stations were recorded), not where it stands today.
        "station": record["plan_summary"].get("station"),
        "defects": defects,
        "n_defects": len(defects),
        "n_captured": sum(d["status"] == "captured" for d in defects),
        "max_capture_error_mm": max(errors) if errors else None,
        "mean_capture_error_mm": sum(errors) / len(errors) if errors else None,
        "max_path_error_mm": max(path_errors) if path_errors else None,
        "faults": [e["data"]["fault"] for e in events if e["kind"] == "fault"],
        "last_position_mm": record["last_position_mm"],
    }
