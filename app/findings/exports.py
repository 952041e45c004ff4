"""The report a crew hands over, as files: CSV (report, findings) and PDF (report).

CSV: the ``csv`` module, UTF-8 with a byte-order mark (so spreadsheets read accents and
other scripts right), one row per defect or finding. A text cell that begins with ``=``,
``+``, ``-``, ``@``, a tab or a carriage return is prefixed with ``'``: a spreadsheet then
shows it as text instead of running it as a formula (OWASP's CSV injection advice).
Numbers the console itself writes (coordinates, errors, sizes) are not text and stay
numbers, negative ones too.

PDF: fpdf2 (pure Python, maintained, embeds a subset of the TrueType font and the PNG
captures, so the file is self-contained; docs/findings.md says why this library).
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path
from typing import Any

from fpdf import FPDF
from fpdf.enums import XPos, YPos

from app.camera.storage import load_png
from app.findings.service import capture_name
from app.findings.store import FindingFilter
from app.findings.vocabulary import KIND_WORDS, SEVERITY_COLOURS, SEVERITY_WORDS
from cdpr_core import CdprError, elevation_words

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
_FILE_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")
FONT_DIRS = (Path("/usr/share/fonts/truetype/dejavu"),)

# fmt: off
REPORT_COLUMNS = (
    "mission", "run_id", "run_date", "started_by", "work_order", "plant", "waypoint", "label",
    "status", "wall", "tube", "across_mm", "elevation_mm", "target_x_mm", "target_y_mm",
    "reached_x_mm", "reached_y_mm", "error_mm", "captured_at", "image", "sharp", "blur_px",
    "sharpness", "settle_s", "settled", "kind", "severity", "note", "measured_size_mm",
    "finding_by", "finding_at",
)
FINDING_COLUMNS = (
    "run_id", "mission_name", "work_order", "waypoint", "label", "wall", "tube", "across_mm",
    "elevation_mm", "inspected_at", "kind", "severity", "note", "measured_size_mm",
    "created_by", "updated_by", "updated_at",
)
# fmt: on


def safe_cell(value: Any) -> Any:
    """A CSV cell a spreadsheet cannot run: text starting with a formula sign gets a ``'``."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return value
    text = str(value)
    return "'" + text if text.startswith(FORMULA_STARTS) else text


def _csv(columns: tuple[str, ...], rows: list[dict[str, Any]]) -> bytes:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\r\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([safe_cell(row.get(c)) for c in columns])
    return out.getvalue().encode("utf-8-sig")


def file_name(*parts: str | None, ext: str) -> str:
    """'wall_b_row_3_2026-12-18_report.csv': the parts, with only file-safe characters."""
    words = [_FILE_UNSAFE.sub("-", p).strip("-.") for p in parts if p]
    return "_".join(w for w in words if w)[:150] + f".{ext}"


def _day(report: dict[str, Any]) -> str:
    return str((report.get("run") or {}).get("created_at") or "")[:10]


def _pair(value: Any, i: int) -> Any:
    return None if value is None else value[i]


def report_rows(report: dict[str, Any]) -> list[dict[str, Any]]:
    run = report.get("run") or {}
    rows = []
    for d in report.get("defects", []):
        finding = d.get("finding") or {}
        capture = d.get("capture") or {}
        rows.append(
            {
                "mission": report.get("mission_name"),
                "run_id": run.get("run_id"),
                "run_date": _day(report),
                "started_by": report.get("started_by"),
                "work_order": report.get("work_order"),
                "plant": report.get("plant"),
                "waypoint": d["waypoint"],
                "label": d.get("label"),
                "status": d.get("status"),
                "wall": d.get("wall"),
                "tube": d.get("tube"),
                "across_mm": d.get("across_mm"),
                "elevation_mm": d.get("elevation_mm"),
                "target_x_mm": _pair(d.get("target_mm"), 0),
                "target_y_mm": _pair(d.get("target_mm"), 1),
                "reached_x_mm": _pair(d.get("reached_mm"), 0),
                "reached_y_mm": _pair(d.get("reached_mm"), 1),
                "error_mm": d.get("error_mm"),
                "captured_at": d.get("captured_at"),
                "image": capture.get("url") if capture.get("image_present") else "no image",
                "sharp": capture.get("sharp"),
                "blur_px": capture.get("blur_px"),
                "sharpness": capture.get("sharpness"),
                "settle_s": d.get("settle_s"),  # arrival to the picture (settle watch)
                "settled": d.get("settled"),
                "kind": finding.get("kind"),
                "severity": finding.get("severity"),
                "note": finding.get("note"),
                "measured_size_mm": finding.get("measured_size_mm"),
                "finding_by": finding.get("updated_by"),
                "finding_at": finding.get("updated_at"),
            }
        )
    return rows


def report_csv(report: dict[str, Any]) -> tuple[bytes, str]:
    """The report's CSV and its file name (mission and date)."""
    name = file_name(report.get("mission_name"), _day(report), "report", ext="csv")
    return _csv(REPORT_COLUMNS, report_rows(report)), name


def findings_csv(findings: list[dict[str, Any]], where: FindingFilter) -> tuple[bytes, str]:
    """The findings' CSV and a file name from what selected them and the newest date."""
    newest = findings[0]["inspected_at"][:10] if findings else None
    missions = {f["mission_name"] for f in findings}
    mission = missions.pop() if len(missions) == 1 else None
    name = file_name("findings", mission, where.work_order, where.wall, newest, ext="csv")
    return _csv(FINDING_COLUMNS, findings), name


def pdf_file_name(report: dict[str, Any]) -> str:
    return file_name(report.get("mission_name"), _day(report), "report", ext="pdf")


# --- PDF -----------------------------------------------------------------------------


def _fmt(value: Any, digits: int = 1, unit: str = "") -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.{digits}f}{unit}"
    return f"{value}{unit}"


class _Pdf(FPDF):
    def __init__(self, title: str) -> None:
        super().__init__(orientation="P", unit="mm", format="A4")
        self.title_text = title
        regular = next(
            (d / "DejaVuSans.ttf" for d in FONT_DIRS if (d / "DejaVuSans.ttf").is_file()), None
        )
        if regular is not None:  # Unicode text: names and notes in any script
            self.add_font("body", "", str(regular))
            self.add_font("body", "B", str(regular.with_name("DejaVuSans-Bold.ttf")))
            self.family = "body"
            self.unicode = True
        else:  # the core font: Latin-1 only, anything else shown as '?'
            self.family = "helvetica"
            self.unicode = False
        self.set_auto_page_break(auto=True, margin=15)
        self.set_title(title)
        self.set_creator("cable-robot inspection console")

    def text_of(self, text: str) -> str:
        return text if self.unicode else text.encode("latin-1", "replace").decode("latin-1")

    def footer(self) -> None:
        self.set_y(-12)
        self.set_font(self.family, "", 8)
        self.set_text_color(110)
        self.cell(
            0, 5, self.text_of(f"{self.title_text} · page {self.page_no()}/{{nb}}"), align="C"
        )

    def line_of(self, text: str, size: float = 9, bold: bool = False, h: float = 4.6) -> None:
        self.set_font(self.family, "B" if bold else "", size)
        self.multi_cell(0, h, self.text_of(text), new_x=XPos.LMARGIN, new_y=YPos.NEXT)

    def pair(self, label: str, value: str, x: float | None = None, w: float = 0) -> None:
        if x is not None:
            self.set_x(x)
        self.set_font(self.family, "B", 9)
        self.cell(30, 5, self.text_of(label))
        self.set_font(self.family, "", 9)
        self.multi_cell(w, 5, self.text_of(value), new_x=XPos.LMARGIN, new_y=YPos.NEXT)


def report_pdf(report: dict[str, Any], data_dir: Path) -> bytes:
    """A self-contained PDF of the report: header, plan summary, one block per defect."""
    run = report.get("run") or {}
    title = f"Inspection report · {report.get('mission_name')} · {_day(report)}"
    pdf = _Pdf(title)
    pdf.alias_nb_pages()
    pdf.add_page()
    pdf.line_of(title, size=15, bold=True, h=8)
    pdf.ln(1)
    station = report.get("station") or {}
    walls = sorted({str(d["wall"]) for d in report.get("defects", []) if d.get("wall")})
    for label, value in (
        ("Plant", report.get("plant") or "—"),
        ("Wall", ", ".join(walls) or station.get("wall") or "—"),
        ("Station", _station_words(station)),
        ("Work order", report.get("work_order") or "—"),
        ("Date", f"{run.get('started_at') or run.get('created_at') or '—'} (UTC)"),
        ("Run by", report.get("started_by") or "—"),
        (
            "Run",
            f"{run.get('run_id')} · {run.get('state')}"
            + (f" · {run['reason']}" if run.get("reason") else ""),
        ),
        ("Plan", _plan_words(report)),
    ):
        pdf.pair(label, str(value))
    pdf.ln(2)
    for defect in report.get("defects", []):
        _defect_block(pdf, defect, data_dir)
    if not report.get("defects"):
        pdf.line_of("This mission has no defects (no waypoint with a dwell).")
    return bytes(pdf.output())


def _station_words(station: dict[str, Any]) -> str:
    if not station:
        return "—"
    return (
        f"{station.get('wall')} wall, P1 at u {station.get('frame_origin_u_mm'):.0f} mm, "
        f"{elevation_words(float(station.get('frame_origin_elevation_mm', 0.0)))}"
    )


def _plan_words(report: dict[str, Any]) -> str:
    return (
        f"planned {_fmt(report.get('duration_planned_s'), 2, ' s')}; "
        f"{report.get('n_captured')} of {report.get('n_defects')} defects captured; "
        f"largest capture error {_fmt(report.get('max_capture_error_mm'), 2, ' mm')}; "
        f"largest path error {_fmt(report.get('max_path_error_mm'), 2, ' mm')}"
    )


IMAGE_W_MM = 62.0
IMAGE_H_MM = 46.5


def _defect_block(pdf: _Pdf, d: dict[str, Any], data_dir: Path) -> None:
    if pdf.get_y() + IMAGE_H_MM + 8 > pdf.h - pdf.b_margin:
        pdf.add_page()
    top = pdf.get_y()
    pdf.set_draw_color(180)
    pdf.line(pdf.l_margin, top, pdf.w - pdf.r_margin, top)
    top += 2
    _image(pdf, d, data_dir, pdf.l_margin, top)
    x = pdf.l_margin + IMAGE_W_MM + 4
    pdf.set_xy(x, top)
    pdf.set_font(pdf.family, "B", 10)
    pdf.multi_cell(
        0,
        5.5,
        pdf.text_of(f"#{d['waypoint'] + 1} · {d.get('label')} · {d.get('status')}"),
        new_x=XPos.LMARGIN,
        new_y=YPos.NEXT,
    )
    width = pdf.w - pdf.r_margin - x - 30
    for label, value in _defect_lines(d):
        pdf.pair(label, value, x=x, w=width)
    pdf.set_y(max(pdf.get_y(), top + IMAGE_H_MM) + 3)


def _defect_lines(d: dict[str, Any]) -> list[tuple[str, str]]:
    place = "—"
    if d.get("wall") is not None:
        place = (
            f"{d['wall']} · tube {d['tube']} · across {d['across_mm']:+.1f} mm · "
            f"{elevation_words(float(d['elevation_mm']))}"
        )
    finding = d.get("finding")
    if finding:
        found = (
            f"{KIND_WORDS[finding['kind']]} · {SEVERITY_WORDS[finding['severity']]}"
            + (f" · {finding['measured_size_mm']:g} mm" if finding.get("measured_size_mm") else "")
            + f" (by {finding['updated_by']}, {str(finding['updated_at'])[:16]})"
        )
    else:
        found = "no finding recorded"
    capture = d.get("capture") or {}
    if capture:
        sharp = (
            f"{'sharp' if capture.get('sharp') else 'blurred'} · blur "
            f"{_fmt(capture.get('blur_px'), 2, ' px')} · Laplacian variance "
            f"{_fmt(capture.get('sharpness'), 1)}"
        )
    else:
        sharp = "—"
    reached = d.get("reached_mm")
    lines = [
        ("Place", place),
        ("Finding", found),
    ]
    if finding and finding.get("note"):
        lines.append(("Note", finding["note"]))
    previous = d.get("previous_finding")
    if previous:
        lines.append(
            (
                "Last outage",
                f"{KIND_WORDS[previous['kind']]} · {SEVERITY_WORDS[previous['severity']]} "
                f"({str(previous['inspected_at'])[:10]})",
            )
        )
    lines += [
        ("Reached", "—" if reached is None else f"({reached[0]:.1f}, {reached[1]:.1f}) mm"),
        ("Error", _fmt(d.get("error_mm"), 2, " mm")),
        ("Sharpness", sharp),
    ]
    if d.get("settle_s") is not None:
        still = "still" if d.get("settled") else "NOT still: the picture may be blurred"
        lines.append(("Settle", f"{d['settle_s']:.2f} s after arrival, {still}"))
    return lines


def _image(pdf: _Pdf, d: dict[str, Any], data_dir: Path, x: float, y: float) -> None:
    name = capture_name(d.get("capture"))
    png = None
    words = "no image"
    if name is not None:
        try:
            png = load_png(data_dir, name)
        except (CdprError, OSError) as exc:
            words = f"no image ({exc})"
    if png is not None:
        pdf.image(io.BytesIO(png), x=x, y=y, w=IMAGE_W_MM, h=IMAGE_H_MM, keep_aspect_ratio=True)
    else:
        pdf.set_draw_color(150)
        pdf.set_fill_color(238)
        pdf.rect(x, y, IMAGE_W_MM, IMAGE_H_MM, style="DF")
        pdf.set_xy(x, y + IMAGE_H_MM / 2 - 3)
        pdf.set_font(pdf.family, "", 9)
        pdf.set_text_color(90)
        pdf.multi_cell(IMAGE_W_MM, 5, pdf.text_of(words), align="C")
        pdf.set_text_color(0)
    finding = d.get("finding")
    if finding:  # a severity swatch in the image's corner, as on the wall map
        colour = SEVERITY_COLOURS[finding["severity"]]
        pdf.set_fill_color(*(int(colour[i : i + 2], 16) for i in (1, 3, 5)))
        pdf.rect(x + IMAGE_W_MM - 6, y + 1, 5, 5, style="F")
