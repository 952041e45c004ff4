"""The camera in the scene: each capture's footprint on the wall, the latest picture in the
Run tab's Camera folder.

The capture thread (app/runs/captures.py) calls ``CameraFeed.captured`` after each picture
is stored. It reads the PNG, shrinks it to a panel-sized image and asks the view and the
panel to show it (viser handles may be updated from any thread). The footprints are those
of the run that captured last: a new run's first picture clears the previous run's.
"""

from __future__ import annotations

import io
import logging
import threading
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from app.camera.storage import load_png
from app.scene.panel import ControlPanel
from app.scene.text import md_text
from app.scene.view import WallView

log = logging.getLogger("cdpr.scene")
PANEL_WIDTH_PX = 320  # the GUI column is about this wide; a smaller image travels fast


class CameraFeed:
    """Shows each stored capture in the scene (see the module docstring)."""

    def __init__(self, view: WallView, panel: ControlPanel, data_dir: Any) -> None:
        self._view = view
        self._panel = panel
        self._data_dir = data_dir
        self._lock = threading.Lock()
        self._run_id: str | None = None
        self._boxes: dict[int, list[float]] = {}

    def captured(self, run_id: str, entry: dict[str, Any]) -> None:
        with self._lock:
            if run_id != self._run_id:
                self._run_id, self._boxes = run_id, {}
            self._boxes[int(entry["waypoint"])] = list(entry["footprint_frame_mm"])
            boxes = list(self._boxes.values())
        self._view.show_footprints(np.array(boxes))
        image = self._small(entry["image"])
        if image is not None:
            self._panel.show_camera(image, caption_md(entry))

    def _small(self, name: str) -> NDArray[np.uint8] | None:
        try:
            png = load_png(self._data_dir, name)
        except Exception:  # noqa: BLE001  (a deleted file: the caption still says where)
            log.warning("scene: capture %s could not be read", name[:12])
            return None
        with Image.open(io.BytesIO(png)) as img:
            height = max(1, round(img.height * PANEL_WIDTH_PX / img.width))
            small = img.resize((PANEL_WIDTH_PX, height), Image.Resampling.BILINEAR)
            return np.asarray(small, dtype=np.uint8)


def caption_md(entry: dict[str, Any]) -> str:
    """What the picture is, in words: where, and whether it is sharp."""
    blur = entry.get("blur_px") or 0.0
    verdict = (
        f"sharp (blur {blur:.2f} px)"
        if entry.get("sharp")
        else f"**not sharp**: blur {blur:.1f} px over {entry.get('max_blur_px', 0):g} px"
    )
    label = md_text(f"#{int(entry['waypoint']) + 1} {entry.get('label', '')}")
    return f"**{label}** · {md_text(entry.get('place', ''))}  \n{verdict}"
