"""The camera's render worker: captures rendered, encoded and stored off the console's process.

A capture is 20-50 ms of numpy and zlib work (docs/camera.md); in the console's process
it would hold the interpreter the realtime dispatcher loop needs. A worker process
renders instead, supervised the way the planning workers are (``SupervisedWorker`` from
app/plans/workers.py: spawned, reaped, replaced when it dies, a death mid-capture said
in words). It gets the scene once, at its start; per capture it takes the exposure's true
poses, the sensors' estimate and a seed, and answers with the stored PNG's name and the
capture's metadata (``Capture.to_dict()``). The PNG is written by the worker, so no
image crosses the pipe.
"""

from __future__ import annotations

import os
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.camera.capture import render_capture
from app.camera.render import WallScene
from app.camera.storage import encode_png, store_png
from app.errors import WorkerStoppedError
from app.plans.workers import Send, SupervisedWorker, serve_requests, start_worker
from cdpr_core import CameraSpec, Plant

RENDER_NICENESS = 10  # added to the worker's nice value: a background job
_STOPPED = (
    "the camera's render worker stopped while rendering this capture (killed, or out of "
    "memory); a new one starts with the next capture"
)


def _serve(conn: Connection, scene: WallScene, camera: CameraSpec, data_dir: str) -> None:
    """The worker's loop: (poses (K, 2), estimate (2,) or None, seed) in, ("capture",
    (name, metadata)) out."""
    start_worker()
    # Pictures can wait, the drive loop cannot: on a machine with fewer free cores than
    # busy threads the scheduler serves the console first (docs/camera.md, the run bench).
    os.nice(RENDER_NICENESS)

    seen = scene

    def answer(
        request: tuple[NDArray[np.float64], Any, int, Plant | None], _send: Send
    ) -> tuple[str, Any]:
        nonlocal seen
        poses, estimate, seed, plant = request
        try:
            if plant is not None:  # the frame's station when the exposure began
                seen = seen.at(plant)
            image, capture = render_capture(seen, camera, poses, seed, estimate_mm=estimate)
            name = store_png(data_dir, encode_png(image))
        except OSError as exc:  # a full or read-only data folder: said in words
            return "unstored", f"{exc.strerror or exc} ({data_dir})"
        except Exception as exc:  # noqa: BLE001  (re-raised in the console)
            return "error", exc
        return "capture", (name, capture.to_dict())

    serve_requests(conn, answer)


class RenderWorker:
    """Renders captures of ``scene`` through ``camera`` into ``data_dir``, one at a time.

    The process starts with the first capture. ``render`` blocks its caller (the capture
    thread of app/runs/captures.py, never the realtime loop) until the worker answers.
    """

    def __init__(
        self, scene: WallScene, camera: CameraSpec, data_dir: str | os.PathLike[str]
    ) -> None:
        self.camera = camera
        self._worker = SupervisedWorker(
            _serve, (scene, camera, os.fspath(data_dir)), "cdpr-camera-worker", _STOPPED
        )

    @property
    def pid(self) -> int | None:
        process = self._worker.process
        return None if process is None else process.pid

    def render(
        self, poses_mm: NDArray[np.float64], estimate_mm: Any, seed: int, plant: Plant | None = None
    ) -> tuple[str, dict[str, Any]]:
        """(PNG name, metadata) of one capture, with the frame at ``plant``'s station (None:
        the scene's own); WorkerStoppedError or the render's own error."""
        kind, value = self._worker.ask((poses_mm, estimate_mm, seed, plant))
        if kind == "error":
            raise value
        if kind == "unstored":
            raise WorkerStoppedError(f"the capture could not be stored: {value}")
        name, metadata = value
        return str(name), dict(metadata)

    def close(self) -> None:
        self._worker.stop()
