"""PNG encoding and content-addressed storage of capture images.

An image is stored once under ``data_dir/captures/ab/abcdef....png``, named by the
SHA-256 of its bytes: a run record refers to it by that name, a restart finds it
where it was, and the same picture taken twice is one file. Names are checked to be
64 lower-case hex digits before they touch the file system, so no name reaches
outside the folder.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from cdpr_core import CdprError, InputError
from cdpr_core._files import atomic_write_bytes

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CAPTURES_DIR = "captures"
# zlib level 1: 9x faster than level 6 on noisy sensor images, for 7 % more bytes.
PNG_COMPRESS_LEVEL = 1
_NAME = re.compile(r"[0-9a-f]{64}")


class CaptureMissingError(CdprError, LookupError):
    """A capture image that is not (or no longer) in the data folder."""


class CaptureCorruptError(CdprError):
    """A stored capture whose bytes no longer match its name."""


def _chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))


def encode_png(image: NDArray[np.uint8]) -> bytes:
    """PNG bytes of an 8-bit grey (H, W) or RGB (H, W, 3) image; the same pixels, the same bytes.

    Written here rather than by Pillow: every row with the "Up" filter (the difference
    to the row above, one numpy subtraction) and zlib level 1. On the noisy sensor
    images that is as small as Pillow's best effort at level 1 and twice as fast
    (docs/camera.md).
    """
    if image.dtype != np.uint8 or not (
        image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)
    ):
        raise InputError(
            f"must be uint8 (H, W) or (H, W, 3), not {image.dtype} {image.shape}", field="image"
        )
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(f"must not be empty, not {image.shape}", field="image")
    height, width = image.shape[:2]
    rows = image.reshape(height, -1)
    raw = np.empty((height, rows.shape[1] + 1), dtype=np.uint8)
    raw[:, 0] = 2  # filter type Up
    raw[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=raw[1:, 1:])  # wraps modulo 256, as PNG wants
    colour = 0 if image.ndim == 2 else 2
    header = struct.pack(">IIBBBBB", width, height, 8, colour, 0, 0, 0)
    return (
        PNG_SIGNATURE
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(raw.tobytes(), PNG_COMPRESS_LEVEL))
        + _chunk(b"IEND", b"")
    )


def decode_png(data: bytes) -> NDArray[Any]:
    """The pixels of PNG bytes."""
    with Image.open(io.BytesIO(data)) as img:
        return np.asarray(img)


def check_name(name: str) -> str:
    """``name`` if it is a capture name (64 lower-case hex digits); InputError otherwise."""
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        shown = repr(name)[:80]
        raise InputError(
            f"{shown} is not a capture name: 64 lower-case hex digits (a SHA-256)", field="name"
        )
    return name


def capture_path(data_dir: str | os.PathLike[str], name: str) -> Path:
    """Where the capture ``name`` lives (checked, not created)."""
    name = check_name(name)
    return Path(data_dir) / CAPTURES_DIR / name[:2] / f"{name}.png"


def store_png(data_dir: str | os.PathLike[str], png_bytes: bytes) -> str:
    """Store PNG bytes atomically under their SHA-256; return that name.

    A crash leaves the file complete or absent, never half written; storing the
    same bytes again is a no-op.
    """
    if not png_bytes.startswith(PNG_SIGNATURE):
        raise InputError("is not a PNG image (its signature is missing)", field="png_bytes")
    name = hashlib.sha256(png_bytes).hexdigest()
    path = capture_path(data_dir, name)
    if path.exists():
        return name
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, png_bytes)
    return name


def load_png(data_dir: str | os.PathLike[str], name: str) -> bytes:
    """The bytes of a stored capture.

    InputError for a name that is not a SHA-256 (nothing is opened),
    CaptureMissingError when the file is gone, CaptureCorruptError when its bytes do
    not hash to its name.
    """
    path = capture_path(data_dir, name)
    try:
        data = path.read_bytes()
    except FileNotFoundError as exc:
        raise CaptureMissingError(
            f"capture {name[:12]}... is not in the data folder (deleted or never stored)"
        ) from exc
    if hashlib.sha256(data).hexdigest() != name:
        raise CaptureCorruptError(
            f"capture {name[:12]}... is damaged: its bytes no longer match its name"
        )
    return data
