"""Findings on the defects of runs: checked against the run's report, stored with who.

The report a finding belongs to is built the way ``GET /runs/{id}/report`` builds it
(without the telemetry, which only feeds the path error), so a finding is accepted
exactly for the defects that report lists as captured.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from app.errors import ConflictError, NotFoundError
from app.findings.store import FindingStore
from app.runs.report import build_report
from cdpr_core import Plant

_SHA256 = re.compile(r"[0-9a-f]{64}")
CAPTURED = ("captured", "no position")  # the camera fired at the defect


def capture_name(capture: dict[str, Any] | None) -> str | None:
    """The stored PNG's SHA-256 name of a report's capture, when it has an image.

    The camera branch's contract gives ``url`` and ``image_present``; the name is the
    64 hex digits of the content-addressed store, taken from an explicit key when there
    is one, else from the URL.
    """
    if not capture or not capture.get("image_present"):
        return None
    for key in ("sha256", "name", "image"):
        value = capture.get(key)
        if isinstance(value, str) and _SHA256.fullmatch(value):
            return value
    found = _SHA256.findall(str(capture.get("url") or ""))
    return found[-1] if found else None


class FindingService:
    """The findings of runs, their history by place, and the reports they appear in."""

    def __init__(
        self, store: FindingStore, dispatcher: Any, plant: Plant | None, data_dir: Path
    ) -> None:
        self.store = store
        self.dispatcher = dispatcher
        self.plant = plant
        self.data_dir = data_dir

    # --- the report, with places, findings, who and the work order ---------------------

    def report(self, run_id: str) -> dict[str, Any]:
        """The run's full report (``GET /runs/{id}/report``), enriched."""
        return self.enrich(self.dispatcher.report(run_id))

    def light_report(self, run_id: str) -> dict[str, Any]:
        """The report without the telemetry pass (no path error): cheap, for writes."""
        runs = self.dispatcher.store
        info = self.dispatcher.get_run(run_id)
        return self.enrich(build_report(info, runs.run_record(run_id), runs.events(run_id), []))

    def enrich(self, report: dict[str, Any]) -> dict[str, Any]:
        run = report.get("run") or {}
        run_id = run.get("run_id")
        meta = self.store.run_meta(run_id) if run_id else None
        mission = self.dispatcher.store.run_record(run_id)["mission"] if run_id else {}
        report["work_order"] = (meta or {}).get("work_order") or mission.get("work_order")
        report["started_by"] = (meta or {}).get("started_by")
        if self.plant is not None:
            report.setdefault("plant", self.plant.plant)
        findings = self.store.for_run(run_id) if run_id else {}
        for defect in report.get("defects", []):
            defect.setdefault("capture", None)
            defect["finding"] = findings.get(defect["waypoint"])
            defect["previous_finding"] = self._previous(defect, run)
        return report

    def _previous(self, defect: dict[str, Any], run: dict[str, Any]) -> dict[str, Any] | None:
        if defect.get("wall") is None or defect.get("tube") is None:
            return None
        before = defect.get("captured_at") or run.get("created_at") or ""
        return self.store.previous_at_place(
            defect["wall"], defect["tube"], defect["elevation_mm"], before, run["run_id"]
        )

    # --- one defect's finding --------------------------------------------------------

    def defect(self, run_id: str, waypoint: int) -> tuple[dict[str, Any], dict[str, Any]]:
        """The report and its entry for ``waypoint``; 404 when the run or the defect does
        not exist, 409 when the run never captured it."""
        report = self.light_report(run_id)
        by_waypoint = {d["waypoint"]: d for d in report["defects"]}
        entry = by_waypoint.get(waypoint)
        if entry is None:
            listed = ", ".join(str(w) for w in by_waypoint) or "none"
            raise NotFoundError(
                f"waypoint {waypoint} is not a defect of run {run_id} (a defect is a waypoint "
                f"with a dwell; this run's: {listed})"
            )
        if entry["status"] not in CAPTURED:
            raise ConflictError(
                f"run {run_id} never captured waypoint {waypoint} ({entry['label']}): it is "
                f"{entry['status']} in the report, so there is nothing seen to record a "
                "finding on; record it on a run that captured this place"
            )
        return report, entry

    def get(self, run_id: str, waypoint: int) -> dict[str, Any]:
        self.dispatcher.get_run(run_id)  # 404 for an unknown run
        finding = self.store.get(run_id, waypoint)
        if finding is None:
            raise NotFoundError(f"waypoint {waypoint} of run {run_id} has no finding yet")
        return finding

    def put(
        self,
        run_id: str,
        waypoint: int,
        value: dict[str, Any],
        who: str,
        *,
        if_match: str | None,
        if_none_match: str | None,
    ) -> tuple[dict[str, Any], bool]:
        report, entry = self.defect(run_id, waypoint)
        capture = entry.get("capture") or {}
        context = {
            "mission_name": report["mission_name"],
            "work_order": report.get("work_order"),
            "label": entry["label"],
            "wall": entry.get("wall"),
            "tube": entry.get("tube"),
            "across_mm": entry.get("across_mm"),
            "elevation_mm": entry.get("elevation_mm"),
            "inspected_at": entry.get("captured_at") or report["run"]["created_at"],
            "capture_url": capture.get("url") if capture.get("image_present") else None,
        }
        return self.store.put(
            run_id, waypoint, value, context, who, if_match=if_match, if_none_match=if_none_match
        )

    def history(self, run_id: str, waypoint: int) -> list[dict[str, Any]]:
        self.dispatcher.get_run(run_id)
        return self.store.history(run_id, waypoint)
