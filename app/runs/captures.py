"""The camera's pictures of a run: exposure windows, the render worker, the capture record.

At each dwell the dispatcher calls ``expose`` at the arrival's control cycle and
``observe`` with every later sync of the run. Until the platform is still, a settle watch
(app/runs/settle_watch.py) judges the string pots' history; the exposure window opens at
its first still cycle (``settle_s`` after arrival), or at the dwell's last exposure,
flagged ``settled: false``. Then ``observe`` collects, cycle by cycle, the simulator's
**true** platform positions over the exposure window (the trace's ``true_mm``; a real
drive has none, so its winch-encoder position stands in), ``exposure_ms`` long at the
control rate: ``round(exposure_s * rate) + 1`` poses from the window's start to its end.
The string pots' estimate at the start is kept beside them. A full window is queued;
nothing else happens in the realtime loop (a few numpy slices a sync and one SQLite row
per capture, as for its event).

A thread of this module's own takes the queue and hands each window to the render worker
process (app/camera/worker.py), which renders, encodes and stores the PNG under
``data_dir/captures`` and answers with its name and metadata; the thread records them in
the run's ``run_captures`` rows. A row is written ``pending`` when the window opens, so a
console that stops before the picture exists leaves a row, which the next start marks
``failed`` in words. States: ``pending``, ``stored``, ``failed`` (with the reason in
words).

A run that ends before a window is full (the last dwell ends the plan) renders the poses
it has, and says so (``exposure_complete: false``).
"""

from __future__ import annotations

import hashlib
import logging
import math
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.camera.render import WallScene
from app.camera.storage import capture_path
from app.camera.worker import RenderWorker
from app.drive.protocol import DriveTrace
from app.runs.settle_gate import sensors_can_tell
from app.runs.settle_watch import Opening, SettleWatch
from app.runs.store import RunStore
from app.settings import EXAMPLES_DIR, Settings
from cdpr_core import CameraSpec, Plant, RobotConfig

log = logging.getLogger("cdpr.captures")
F64 = NDArray[np.float64]
Listener = Callable[[str, dict[str, Any]], None]
THUMBNAIL_WIDTH_PX = 320
STOPPED_BEFORE_RENDERED = "the console stopped before the picture was rendered"


@dataclass
class _Exposure:
    """An exposure window being filled from the drive's traces (dispatcher thread only)."""

    run_id: str
    defect: dict[str, Any]
    t0_s: float  # drive time of the window's first cycle
    needed: int  # poses from the window's start to its end
    estimate_mm: tuple[float, float] | None
    plant: Plant  # the frame's station when the window opened
    settle: dict[str, Any] = field(default_factory=dict)  # settle_s, settled, source, note
    chunks: list[F64] = field(default_factory=list)
    have: int = 0


@dataclass(frozen=True)
class _Job:
    run_id: str
    defect: dict[str, Any]
    poses_mm: F64
    estimate_mm: tuple[float, float] | None
    complete: bool
    pose_source: str
    plant: Plant
    settle: dict[str, Any]


def capture_seed(run_id: str, waypoint: int) -> int:
    """The sensor noise's seed of a run's waypoint: the same capture, the same bytes."""
    digest = hashlib.sha256(f"{run_id}/{waypoint}".encode()).digest()
    return int.from_bytes(digest[:4], "big")


def _finite_xy(point: F64) -> tuple[float, float] | None:
    if not np.isfinite(point).all():
        return None
    return float(point[0]), float(point[1])


class CaptureJobs:
    """Exposure windows, their rendering off the loop, and the run's capture rows."""

    def __init__(
        self,
        store: RunStore,
        scene: WallScene,
        renderer: RenderWorker,
        data_dir: Path,
        plant: Callable[[], Plant] | None = None,
        sensor_step_mm: float = 0.0,
    ) -> None:
        """``sensor_step_mm``: the string pots' resolution or noise, mm; too coarse for the
        camera's blur limit, the settle watch waits the plan's predicted settle instead."""
        if not (math.isfinite(sensor_step_mm) and sensor_step_mm >= 0):
            raise ValueError(
                f"sensor_step_mm must be a finite number >= 0 mm, got {sensor_step_mm}"
            )
        self.store = store
        self.scene = scene
        # Where the frame stands now (app/plant): a station move moves what the camera sees.
        self._plant = plant or (lambda: scene.plant)
        self.camera: CameraSpec = renderer.camera
        self.renderer = renderer
        self.data_dir = Path(data_dir)
        self._open: list[_Exposure] = []
        self._watches: list[SettleWatch] = []
        self._use_model = not sensors_can_tell(self.camera, sensor_step_mm)
        self._queue: queue.Queue[_Job | None] = queue.Queue()
        self._listeners: list[Listener] = []
        self._thread: threading.Thread | None = None
        self._idle = threading.Condition()
        self._busy = 0  # jobs queued or rendering

    # --- the dispatcher's side (realtime loop: cheap) ----------------------------------

    def expose(self, run_id: str, defect: dict[str, Any], trace: DriveTrace, row: int) -> None:
        """The platform arrived at ``defect`` at the trace's cycle ``row``: watch it settle,
        then open the exposure window (``observe``)."""
        arrival_s = float(trace.t_s[row])
        self._watches.append(SettleWatch(run_id, defect, self.camera, arrival_s, self._use_model))
        self.store.put_capture(run_id, int(defect["waypoint"]), "pending", _basics(defect))
        with self._idle:
            self._busy += 1

    def _open_window(self, watch: SettleWatch, opening: Opening, trace: DriveTrace) -> None:
        rate = trace.telemetry.control_rate_hz
        needed = max(1, round(self.camera.exposure_s * rate)) + 1
        row = int(np.searchsorted(trace.t_s, opening.t0_s - 0.5 / rate))
        estimate = _finite_xy(trace.position_mm[min(row, trace.cycles - 1)])
        exposure = _Exposure(
            watch.run_id, watch.defect, opening.t0_s, needed, estimate, self._plant(),
            opening.settle,
        )  # fmt: skip
        self._open.append(exposure)
        # The row says when the picture was taken before it is rendered (one row, as at
        # arrival): a reader sees the settle as soon as the shutter opens.
        waypoint = int(watch.defect["waypoint"])
        self.store.put_capture(
            watch.run_id, waypoint, "pending", {**_basics(watch.defect), **opening.settle}
        )

    def observe(self, run_id: str, trace: DriveTrace) -> None:
        """Judge the settling platforms of ``run_id`` on this sync's sensed poses, then add
        its true poses to the open windows; queue full ones."""
        for watch in list(self._watches):
            if watch.run_id != run_id:  # the run ended without run_ended: never mix runs
                self._abandon(watch)
                continue
            opening = watch.feed(trace)
            if opening is not None:
                self._watches.remove(watch)
                self._open_window(watch, opening, trace)
        if not self._open:
            return
        true = trace.true_mm
        poses = trace.drive_position_mm if true is None else true
        half_cycle_s = 0.5 / trace.telemetry.control_rate_hz
        for exposure in list(self._open):
            if exposure.run_id != run_id:  # the run ended without run_ended: never mix runs
                self._submit(exposure, trace)
                continue
            first = int(np.searchsorted(trace.t_s, exposure.t0_s - half_cycle_s))
            rows = poses[first : first + exposure.needed - exposure.have]
            if rows.size:
                exposure.chunks.append(np.array(rows, dtype=np.float64))
                exposure.have += rows.shape[0]
            if exposure.have >= exposure.needed:
                self._submit(exposure, trace)

    def run_ended(self, run_id: str) -> None:
        """The run released the drive: render what its open windows have; a platform still
        settling gets no picture, in words."""
        for watch in [w for w in self._watches if w.run_id == run_id]:
            self._abandon(watch)
        for exposure in [e for e in self._open if e.run_id == run_id]:
            self._submit(exposure, None)

    def _abandon(self, watch: SettleWatch) -> None:
        self._watches.remove(watch)
        self._fail(watch.run_id, watch.defect, "the run ended while the platform settled")

    def _submit(self, exposure: _Exposure, trace: DriveTrace | None) -> None:
        self._open.remove(exposure)
        source = "true" if trace is None or trace.true_mm is not None else "encoders"
        if not exposure.chunks:
            self._fail(exposure.run_id, exposure.defect, "the run ended before the exposure began")
            return
        self._queue.put(
            _Job(
                exposure.run_id,
                exposure.defect,
                np.concatenate(exposure.chunks),
                exposure.estimate_mm,
                exposure.have >= exposure.needed,
                source,
                exposure.plant,
                exposure.settle,
            )
        )
        self._start()

    # --- the capture thread ------------------------------------------------------------

    def _start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._serve, name="cdpr-captures", daemon=True)
            self._thread.start()

    def _serve(self) -> None:
        while (job := self._queue.get()) is not None:
            try:
                self._render(job)
            except Exception as exc:  # noqa: BLE001  (a capture fails, the console goes on)
                log.exception("capture of run %s failed", job.run_id)
                self._fail(job.run_id, job.defect, f"the capture could not be rendered: {exc}")

    def _render(self, job: _Job) -> None:
        waypoint = int(job.defect["waypoint"])
        name, metadata = self.renderer.render(
            job.poses_mm, job.estimate_mm, capture_seed(job.run_id, waypoint), job.plant
        )
        data = {
            **_basics(job.defect),
            **metadata,
            **self._geometry(job.defect, metadata, job.plant),
            "exposure_complete": job.complete,
            "pose_source": job.pose_source,
            **job.settle,
        }
        self.store.put_capture(job.run_id, waypoint, "stored", data, image=name)
        self._done()
        for listener in list(self._listeners):
            try:
                listener(job.run_id, self._entry(job.run_id, self._row(job.run_id, waypoint)))
            except Exception:  # noqa: BLE001  (a viewer's trouble is not the capture's)
                log.exception("a capture listener failed")

    def _geometry(
        self, defect: dict[str, Any], metadata: dict[str, Any], plant: Plant
    ) -> dict[str, Any]:
        """Where the target and the tube axes fall in the picture (for the page's large view)
        and the position error as a vector (true minus the sensors' estimate)."""
        s = self.camera.mm_per_px
        x, y = metadata["pose_mm"]
        tx, ty = defect["target_mm"]
        wall = plant.station_wall
        u0 = plant.station.frame_origin_u_mm
        tubes = list(metadata["tubes"])
        axes_x = np.asarray(wall.tube_axis_u_mm(np.asarray(tubes, dtype=np.int64))) - u0
        estimate = metadata.get("estimate_mm")
        return {
            "target_px": [
                self.camera.width_px / 2 + (tx - x) / s,
                self.camera.height_px / 2 - (ty - y) / s,
            ],  # fmt: skip
            "tube_axes_px": [
                {"tube": n, "col_px": self.camera.width_px / 2 + (float(ax) - x) / s}
                for n, ax in zip(tubes, axes_x.tolist(), strict=True)
            ],
            "position_error_xy_mm": None
            if estimate is None
            else [x - float(estimate[0]), y - float(estimate[1])],
        }

    def _fail(self, run_id: str, defect: dict[str, Any], reason: str) -> None:
        waypoint = int(defect["waypoint"])
        self.store.put_capture(run_id, waypoint, "failed", _basics(defect), reason=reason)
        self._done()

    def _done(self) -> None:
        with self._idle:
            self._busy -= 1
            self._idle.notify_all()

    def wait_idle(self, timeout_s: float = 30.0) -> bool:
        """Wait until every opened capture is stored or failed (tests, benches, shutdown)."""
        with self._idle:
            return self._idle.wait_for(lambda: self._busy <= 0, timeout_s)

    def add_listener(self, listener: Listener) -> None:
        """Called from the capture thread with (run_id, entry) after each stored capture."""
        self._listeners.append(listener)

    def close(self, timeout_s: float = 10.0, *, stop_worker: bool = True) -> None:
        """Finish the queued captures (within ``timeout_s``), then stop the worker (unless
        another CaptureJobs shares it: benches)."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join(timeout_s)
            self._thread = None
        if stop_worker:
            self.renderer.close()

    # --- reading ---------------------------------------------------------------------

    def _row(self, run_id: str, waypoint: int) -> dict[str, Any] | None:
        return next((r for r in self.store.captures(run_id) if r["waypoint"] == waypoint), None)

    def listing(self, run_id: str) -> list[dict[str, Any]]:
        """Every capture of the run with its metadata and its image's URL and presence."""
        return [self._entry(run_id, row) for row in self.store.captures(run_id)]

    def by_waypoint(self, run_id: str) -> dict[int, dict[str, Any]]:
        """``listing`` keyed by waypoint (for the report)."""
        return {entry["waypoint"]: entry for entry in self.listing(run_id)}

    def image_name(self, run_id: str, waypoint: int) -> dict[str, Any] | None:
        return self._row(run_id, waypoint)

    def _entry(self, run_id: str, row: dict[str, Any] | None) -> dict[str, Any]:
        if row is None:
            return {}
        image = row["image"]
        present = image is not None and capture_path(self.data_dir, image).is_file()
        url = f"/api/v1/runs/{run_id}/captures/{row['waypoint']}"
        if row["state"] == "pending":
            note = "being rendered"
        elif row["state"] == "failed":
            note = f"no picture: {row['reason']}"
        elif not present:
            note = "the picture's file is missing from the data folder (deleted)"
        else:
            note = ""
        data = row["data"]
        return {
            **data,
            "waypoint": row["waypoint"],
            "state": row["state"],
            "at": row["at"],
            "image": image,
            "image_present": present,
            "image_note": note,
            "url": url if image is not None else None,
            "thumbnail_url": f"{url}?width={THUMBNAIL_WIDTH_PX}" if image is not None else None,
            "sharp": data.get("sharp"),
            "blur_px": data.get("blur_px"),
            "sharpness": data.get("sharpness"),
            "settle_s": data.get("settle_s"),
            "settled": data.get("settled"),
        }


def _basics(defect: dict[str, Any]) -> dict[str, Any]:
    return {
        "waypoint": int(defect["waypoint"]),
        "label": defect["label"],
        "target_mm": defect["target_mm"],
        "dwell_s": defect["dwell_s"],
    }


def camera_scene(settings: Settings, plant: Plant) -> WallScene:
    """The wall the console's camera sees at ``plant``'s station: the ground-truth file
    beside the robot file (the operator's missions folder first, then the shipped
    examples), checked now, so a bad file stops the start with its field named."""
    return WallScene.load(plant, _beside(settings, "wall_defects.json"))


def build_captures(
    settings: Settings,
    robot: RobotConfig,
    store: RunStore,
    scene: WallScene,
    plant: Callable[[], Plant] | None = None,
) -> CaptureJobs:
    """The camera of a console: its captures recorded in ``store``, rendered by one worker,
    seeing the wall where ``plant()`` says the frame stands at each exposure. Captures a
    previous console left pending will never be rendered: they say so."""
    store.fail_pending_captures(STOPPED_BEFORE_RENDERED)
    worker = RenderWorker(scene, robot.camera, settings.data_dir)
    return CaptureJobs(store, scene, worker, settings.data_dir, plant)


def _beside(settings: Settings, name: str) -> Path:
    own = settings.user_missions_dir / name
    return own if own.is_file() else EXAMPLES_DIR / name
