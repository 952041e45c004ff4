"""The plant the console works in: its walls (read-only) and where the frame stands now.

The walls come from the plant file (``missions/plant.json`` by default), read once at
start-up; a bad file refuses the start in words, as the robot file does. The station is
mutable: a move of the frame is recorded in ``data_dir/plant_station.json``, written
atomically (a crash leaves the old station or the new one), so a restart keeps it, and
the shipped plant file is never written. A file rather than a SQLite table: it is one
small value that changes a few times a day, a crew can read it, and the same atomic
write that the mission files use makes it durable. Each move is also logged
(``station_history`` in the file, the last ``HISTORY_KEPT`` moves) so an audit can tell
where the frame stood when.

The station's version (its ETag) is a hash of the station: ``PUT /plant/station`` must
send it, so two operators cannot move the frame past each other.
"""

from __future__ import annotations

import hashlib
import json
import logging
import threading
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from app.errors import PreconditionError
from cdpr_core import InputError, MissionFileError, Plant, RobotConfig, Station
from cdpr_core._files import atomic_write_text, problems_from_validation

log = logging.getLogger(__name__)

STATION_FILE = "plant_station.json"
STATION_FILE_VERSION = 1
HISTORY_KEPT = 200


def station_version(station: Station) -> str:
    blob = json.dumps(station.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class PlantService:
    """The plant's walls and the frame's current station, moved only with its version."""

    def __init__(self, plant_path: Path, robot: RobotConfig, data_dir: Path) -> None:
        self.robot = robot
        self.plant_path = plant_path
        self.station_path = data_dir / STATION_FILE
        shipped = Plant.load(plant_path, robot)  # MissionFileError naming the field: no start
        self._lock = threading.Lock()
        self._history: list[dict[str, Any]] = []
        self._listeners: list[Callable[[Plant], None]] = []
        self._plant = self._recorded(shipped)

    def _recorded(self, shipped: Plant) -> Plant:
        """The shipped plant at the recorded station, if one was recorded."""
        if not self.station_path.is_file():
            return shipped
        path = str(self.station_path)
        try:
            raw = json.loads(self.station_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise MissionFileError(path, f"cannot read the recorded station: {exc}") from exc
        if not isinstance(raw, dict) or raw.get("schema_version") != STATION_FILE_VERSION:
            raise MissionFileError(
                path, f"not a station file of version {STATION_FILE_VERSION}: {str(raw)[:80]}"
            )
        try:
            station = Station.model_validate(raw.get("station"))
        except ValidationError as exc:
            raise MissionFileError(path, problems_from_validation(exc)) from exc
        try:
            moved = shipped.with_station(station, self.robot)
        except InputError as exc:
            # The plant file changed under a recorded station: say which, and how to go on.
            raise MissionFileError(
                path,
                f"the recorded station no longer fits {self.plant_path}: {exc}; move the "
                "frame again, or delete this file to start at the plant file's station",
            ) from exc
        history = raw.get("station_history", [])
        self._history = history if isinstance(history, list) else []
        return moved

    @property
    def plant(self) -> Plant:
        """The plant with the frame at its current station (an immutable snapshot)."""
        with self._lock:
            return self._plant

    @property
    def station(self) -> Station:
        return self.plant.station

    @property
    def version(self) -> str:
        return station_version(self.station)

    def move(
        self,
        station: Station,
        if_match: str | None,
        while_no_run: Callable[[Callable[[], Plant]], Plant] | None = None,
    ) -> Plant:
        """Record that the frame now stands at ``station``; the moved plant.

        ``if_match`` must be the current version (428 without, 412 when stale); a station
        on an unknown wall or with the frame off its wall is refused naming the field
        (InputError, 422). ``while_no_run`` runs the change under the dispatcher's lock,
        refusing it while a run is active (409). Nothing is written on a refusal.
        """
        if if_match is None:
            raise PreconditionError(
                "send the station's current version in If-Match (GET /api/v1/plant gives it "
                "as the ETag), so that another operator's move is not overwritten",
                status_override=428,
            )
        with self._lock:
            current = self._plant
            now = station_version(current.station)
            if if_match.strip().strip('"') not in (now, "*"):
                raise PreconditionError(
                    f"the station changed since version {if_match}: it is now at {now}; "
                    "GET /api/v1/plant again and check where the frame stands"
                )
            moved = current.with_station(station, self.robot)

            def commit() -> Plant:
                self._save(moved)
                self._plant = moved
                return moved

            result = commit() if while_no_run is None else while_no_run(commit)
        log.info("frame moved to %s", station.model_dump())
        for listener in list(self._listeners):
            try:
                listener(result)
            except Exception:  # a listener (the scene) must not undo a recorded move
                log.exception("a listener of the station failed")
        return result

    def on_move(self, listener: Callable[[Plant], None]) -> None:
        """Call ``listener(plant)`` after each recorded move (the scene redraws the wall)."""
        self._listeners.append(listener)

    def _save(self, moved: Plant) -> None:
        at = datetime.now(UTC).isoformat(timespec="seconds")
        entry = {"at": at, **moved.station.model_dump()}
        history = [*self._history, entry][-HISTORY_KEPT:]
        document = {
            "schema_version": STATION_FILE_VERSION,
            "note": f"where the frame stands on {moved.plant}; the walls are in {self.plant_path}",
            "station": moved.station.model_dump(),
            "station_history": history,
        }
        self.station_path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.station_path, json.dumps(document, indent=2) + "\n")
        self._history = history
