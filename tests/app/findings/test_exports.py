"""The report as CSV and PDF, and the findings as CSV: safe cells, file names, and a PDF
that pdftoppm renders and pdftotext reads (labels, tube numbers, findings, the image)."""

from __future__ import annotations

import csv
import io
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from app.camera import WallScene
from app.camera.capture import render_capture
from app.camera.storage import encode_png, store_png
from app.findings.exports import report_pdf, safe_cell
from cdpr_core import Plant, RobotConfig

from .conftest import OPERATOR, ROOT, VIEWER

SCREENSHOT = ROOT / "docs" / "screenshots" / "16_report_pdf.png"
# CDPR_SCREENSHOTS=1 keeps the rendered page as the docs' screenshot (else only tmp_path).
KEEP_SCREENSHOTS = os.environ.get("CDPR_SCREENSHOTS") == "1"
HOSTILE = '=HYPERLINK("http://evil","x") Rißbildung ✓'
pytestmark = pytest.mark.skipif(
    shutil.which("pdftoppm") is None, reason="poppler-utils missing: make pdftools"
)


def _rows(body: bytes) -> list[dict[str, str]]:
    assert body.startswith(b"\xef\xbb\xbf")  # UTF-8 with its mark: spreadsheets read it so
    return list(csv.DictReader(io.StringIO(body.decode("utf-8-sig"))))


@pytest.mark.parametrize(
    ("value", "cell"),
    [
        ("=1+1", "'=1+1"), ("+41 79", "'+41 79"), ("-2 mm", "'-2 mm"), ("@SUM(A1)", "'@SUM(A1)"),
        ("\tx", "'\tx"), ("\rx", "'\rx"), ("crack", "crack"), (-23.8, -23.8), (None, ""),
        (True, "true"),
    ],
)  # fmt: skip
def test_a_cell_that_a_spreadsheet_would_run_is_neutralised(value: Any, cell: Any) -> None:
    assert safe_cell(value) == cell


def test_the_report_and_findings_csv_are_utf8_safe_and_named_after_mission_and_date(
    client: TestClient, run: dict[str, Any]
) -> None:
    url = f"/api/v1/runs/{run['run_id']}"
    finding = {"kind": "corrosion", "severity": "monitor", "note": HOSTILE}
    assert client.put(f"{url}/defects/1/finding", json=finding, headers=OPERATOR).status_code == 201
    r = client.get(f"{url}/report.csv", headers=VIEWER)
    assert r.status_code == 200 and r.headers["content-type"] == "text/csv; charset=utf-8"
    day = run["created_at"][:10]
    assert r.headers["content-disposition"] == (
        f'attachment; filename="wall_b_row_3_{day}_report.csv"'
    )
    rows = _rows(r.content)
    assert [row["waypoint"] for row in rows] == ["1", "2"]
    assert rows[0]["note"] == "'" + HOSTILE and rows[0]["kind"] == "corrosion"
    assert rows[0]["work_order"] == "WO-4711" and rows[0]["started_by"] == "j.doe"
    assert rows[0]["image"] == "no image" and rows[1]["kind"] == ""
    assert float(rows[1]["across_mm"]) < 0  # a number stays a number, negative too

    r = client.get("/api/v1/findings.csv", params={"work_order": "WO-4711"}, headers=VIEWER)
    assert r.status_code == 200
    assert r.headers["content-disposition"] == (
        f'attachment; filename="findings_wall_b_row_3_WO-4711_{day}.csv"'
    )
    (row,) = _rows(r.content)
    assert row["note"] == "'" + HOSTILE and row["tube"] == rows[0]["tube"]


def _text(pdf: Path) -> str:
    return subprocess.run(["pdftotext", "-layout", str(pdf), "-"], check=True,
                          capture_output=True, text=True).stdout  # fmt: skip


def _first_page(pdf: Path, out: Path) -> Image.Image:
    subprocess.run(["pdftoppm", "-png", "-r", "80", "-f", "1", "-l", "1", "-singlefile",
                    str(pdf), str(out.with_suffix(""))], check=True)  # fmt: skip
    return Image.open(out).convert("RGB")


def test_the_report_pdf_has_the_labels_tubes_findings_and_no_image_in_words(
    client: TestClient, run: dict[str, Any], tmp_path: Path
) -> None:
    url = f"/api/v1/runs/{run['run_id']}"
    finding = {"kind": "weld_defect", "severity": "repair_now", "note": "undercut at the fin weld"}
    assert client.put(f"{url}/defects/2/finding", json=finding, headers=OPERATOR).status_code == 201
    r = client.get(f"{url}/report.pdf", headers=VIEWER)
    assert r.status_code == 200 and r.headers["content-type"] == "application/pdf"
    assert r.content.startswith(b"%PDF-")
    assert r.headers["content-disposition"].endswith(f'_{run["created_at"][:10]}_report.pdf"')
    pdf = tmp_path / "report.pdf"
    pdf.write_bytes(r.content)
    report = client.get(f"{url}/report", headers=VIEWER).json()
    text = _text(pdf)
    for label in ("Plant", "Unit 2 boiler", "Wall", "Station", "Work order", "WO-4711", "Date",
                  "Run by", "j.doe", "Plan", "Place", "Finding", "Reached", "Error",
                  "Sharpness", "tube 14", "tube 7", "weld defect · repair now",
                  "undercut at the fin weld", "no finding recorded", "no image"):  # fmt: skip
        assert label in text, label
    for defect in report["defects"]:
        assert f"tube {defect['tube']}" in text
    page = np.asarray(_first_page(pdf, tmp_path / "page.png").convert("L"))
    assert page.shape[0] > page.shape[1] > 500 and (page < 128).mean() > 0.01  # text on paper


def test_the_report_pdf_embeds_the_capture_image(
    client: TestClient, run: dict[str, Any], tmp_path: Path
) -> None:
    """A capture as the camera branch reports it: the PNG from the content-addressed store."""
    plant = Plant.load(ROOT / "missions" / "plant.json")
    camera = RobotConfig.load(ROOT / "missions" / "robot.json").camera
    scene = WallScene.load(plant, ROOT / "missions" / "wall_defects.json")
    services = client.app.state.services  # type: ignore[attr-defined]
    url = f"/api/v1/runs/{run['run_id']}"
    finding = {"kind": "pitting", "severity": "monitor", "note": "pits, largest 2 mm",
               "measured_size_mm": 2.0}  # fmt: skip
    client.put(f"{url}/defects/1/finding", json=finding, headers=OPERATOR)
    report = services.findings.report(run["run_id"])
    for defect in report["defects"][:1]:
        image, meta = render_capture(scene, camera, [defect["target_mm"]], seed=7)
        name = store_png(services.settings.data_dir, encode_png(image))
        defect["capture"] = {"url": f"/api/v1/captures/{name}.png", "image_present": True,
                             "sharp": meta.sharp, "blur_px": meta.blur_px,
                             "sharpness": meta.sharpness}  # fmt: skip
    pdf = tmp_path / "report.pdf"
    pdf.write_bytes(report_pdf(report, services.settings.data_dir))
    listing = subprocess.run(["pdfimages", "-list", str(pdf)], check=True, capture_output=True,
                             text=True).stdout  # fmt: skip
    assert len(listing.strip().splitlines()) == 3  # two header lines and the one capture
    text = _text(pdf)
    assert "sharp · blur 0.00 px · Laplacian variance" in text and "pitting · monitor" in text
    assert text.count("no image") == 1  # the second defect has none
    page = _first_page(pdf, tmp_path / "page.png")
    if KEEP_SCREENSHOTS:
        page.save(SCREENSHOT)
    # The image box (left column, under the header) holds the picture's many grey levels.
    box = np.asarray(page.convert("L"))[int(page.height * 0.24) : int(page.height * 0.36), 40:230]
    assert len(np.unique(box)) > 40
