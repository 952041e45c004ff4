"""The inspection camera: the wall's appearance, capture rendering, PNG storage.

In runs (app/runs/captures.py): the render worker (``app.camera.worker``) renders
``render_capture`` from the simulator's true poses over each dwell's exposure,
``store_png(encode_png(image))`` keeps the picture, and the run record holds the
``Capture`` metadata and the name (docs/camera.md).
"""

from app.camera.capture import Capture, laplacian_variance, render_capture
from app.camera.defects import (
    DEFAULT_DEFECTS_FILE,
    DEFECT_KINDS,
    ButtWeld,
    Defect,
    WallDefects,
    defect_problems,
)
from app.camera.render import WallScene, exposure_weights, pixel_of, render_exposure
from app.camera.storage import (
    CaptureCorruptError,
    CaptureMissingError,
    capture_path,
    check_name,
    decode_png,
    encode_png,
    load_png,
    store_png,
)

__all__ = [
    "DEFAULT_DEFECTS_FILE",
    "DEFECT_KINDS",
    "ButtWeld",
    "Capture",
    "CaptureCorruptError",
    "CaptureMissingError",
    "Defect",
    "WallDefects",
    "WallScene",
    "capture_path",
    "check_name",
    "decode_png",
    "defect_problems",
    "encode_png",
    "exposure_weights",
    "laplacian_variance",
    "load_png",
    "pixel_of",
    "render_capture",
    "render_exposure",
    "store_png",
]
