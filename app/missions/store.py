"""Mission files in one folder: validated names, atomic writes, optimistic versions.

A mission's version is a hash of its file's bytes; it is the HTTP ETag, and a
PUT or DELETE must name it in If-Match so two clients never overwrite each
other unknowingly. ``robot.json`` lives in the same folder and is not a mission.
"""

from __future__ import annotations

import hashlib
import re
import threading
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from app.errors import ConflictError, InvalidFieldError, NotFoundError, PreconditionError
from cdpr_core import Mission, MissionFileError
from cdpr_core._files import atomic_write_text

# The name rule, also the JSON Schema pattern of every mission name in the API: a letter
# or digit first, then letters, digits, '_', '-' and single dots, never a dot last.
MISSION_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_-]*(\.[A-Za-z0-9_-]+)*$"
MISSION_NAME_MAX = 64
# The rule in words: the one message for a name refused anywhere (REST, scene, files).
MISSION_NAME_RULE = (
    f"mission names are 1 to {MISSION_NAME_MAX} characters of letters, digits, '_', '.' and "
    "'-', starting with a letter or digit, with no '..', no final '.' and no path separators"
)
_MISSION_NAME = re.compile(MISSION_NAME_PATTERN)
# robot.json, robot_compliant.json, plant.json, wall_defects.json: the files beside the
# shipped examples.
RESERVED = {
    "robot": "the robot file",
    "robot_compliant": "the compliant installation's robot file (bench/bench_settle.py)",
    "plant": "the plant file",
    "wall_defects": "the wall's ground-truth defects file",
}


class MissionNameError(InvalidFieldError, ValueError):
    """A mission name that cannot be a file name here (422 naming the field)."""

    def __init__(self, reason: str, *, field: str = "name") -> None:
        super().__init__(reason, field=field)


def validate_mission_name(name: str) -> str:
    """1-64 of A-Z a-z 0-9 _ . -, starting with a letter or digit; no '..'; not 'robot',
    'plant' or 'wall_defects'."""
    if len(name) > MISSION_NAME_MAX or not _MISSION_NAME.fullmatch(name):
        raise MissionNameError(MISSION_NAME_RULE)
    if name.lower() in RESERVED:
        raise MissionNameError(f"'{name}' is reserved for {RESERVED[name.lower()]}")
    return name


def is_mission_name(name: str) -> bool:
    """True when ``name`` passes the name rule (a file the store lists)."""
    try:
        validate_mission_name(name)
    except MissionNameError:
        return False
    return True


def version_of(raw: bytes) -> str:
    return hashlib.sha256(raw).hexdigest()[:16]


@dataclass(frozen=True)
class MissionEntry:
    """One file in the folder: a valid mission, or the reason it is not one."""

    name: str
    version: str
    modified_at: str
    mission: Mission | None
    error: str | None = None
    read_only: bool = False  # an example shipped with the console: copy it to change it


class MissionStore:
    """Thread-safe CRUD over ``<folder>/<name>.json``, the operators' own missions, with the
    examples shipped in ``examples`` listed beside them, read-only (a mission of the same
    name in ``folder`` hides its example)."""

    def __init__(self, folder: Path, examples: Path | None = None) -> None:
        self.folder = folder
        self.examples = (
            None if examples is None or examples.resolve() == folder.resolve() else examples
        )
        folder.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        # Parsed files by path with the (mtime, ctime, size, inode) they were read at, so that
        # a listing re-reads and re-validates only the files that changed (a save renames a
        # new file in: a new inode). Entries are shared: read-only (Mission is frozen).
        self._parsed: dict[Path, tuple[tuple[int, int, int, int], MissionEntry]] = {}
        self.swept = self._sweep_temporaries()

    def _sweep_temporaries(self) -> list[str]:
        """Remove what a save killed mid-write left: ``.<name>.json.<random>.tmp``.

        The mission file itself is intact (the write goes to the temporary and is
        renamed over it), so the half-written temporary is only clutter.
        """
        swept = []
        for tmp in self.folder.glob(".*.json.*.tmp"):
            tmp.unlink(missing_ok=True)
            swept.append(tmp.name)
        return swept

    def _path(self, name: str) -> Path:
        return self.folder / f"{validate_mission_name(name)}.json"

    def _example(self, name: str) -> Path | None:
        """The shipped example of that name, when there is one and no own mission hides it."""
        if self.examples is None:
            return None
        path = self.examples / f"{validate_mission_name(name)}.json"
        return path if path.is_file() else None

    def _entry(self, path: Path, read_only: bool = False) -> MissionEntry:
        stat = path.stat()  # before the read: a change in between is re-read next time
        seen = (stat.st_mtime_ns, stat.st_ctime_ns, stat.st_size, stat.st_ino)
        cached = self._parsed.get(path)
        if cached is not None and cached[0] == seen:
            return cached[1]
        raw = path.read_bytes()
        modified = datetime.fromtimestamp(stat.st_mtime, UTC).isoformat()
        try:
            mission, error = Mission.load(path), None
        except MissionFileError as exc:
            mission, error = None, str(exc)
        entry = MissionEntry(path.stem, version_of(raw), modified, mission, error, read_only)
        self._parsed[path] = (seen, entry)
        return entry

    @staticmethod
    def _files(folder: Path) -> dict[str, Path]:
        return {
            path.stem: path for path in sorted(folder.glob("*.json")) if is_mission_name(path.stem)
        }

    def list(self) -> list[MissionEntry]:
        """Every mission file, valid or not (an invalid one says why), sorted by name; the
        examples not hidden by an own mission of the same name are marked read-only."""
        own = self._files(self.folder)
        examples = {} if self.examples is None else self._files(self.examples)
        entries = [self._entry(path) for path in own.values()]
        entries += [self._entry(p, read_only=True) for n, p in examples.items() if n not in own]
        return sorted(entries, key=lambda e: e.name)

    def get(self, name: str) -> MissionEntry:
        path = self._path(name)
        if path.exists():
            return self._entry(path)
        example = self._example(name)
        if example is None:
            raise NotFoundError(f"no mission named '{name}'")
        return self._entry(example, read_only=True)

    def _refuse_example(self, name: str) -> None:
        if not self._path(name).exists() and self._example(name) is not None:
            raise ConflictError(
                f"'{name}' is an example shipped with the console and cannot be changed here: "
                "save your copy under another name",
                field="name",
            )

    def create(self, mission: Mission) -> MissionEntry:
        path = self._path(mission.name)
        with self._lock:
            self._refuse_example(mission.name)
            if path.exists():
                raise ConflictError(
                    f"a mission named '{mission.name}' exists already: PUT it with its version "
                    "in If-Match to replace it"
                )
            atomic_write_text(path, mission.to_json() + "\n")
            return self._entry(path)

    def replace(self, name: str, mission: Mission, if_match: str | None) -> MissionEntry:
        path = self._path(name)
        if mission.name != name:
            raise ConflictError(
                f"the body's name '{mission.name}' differs from the path's '{name}'", field="name"
            )
        with self._lock:
            self._refuse_example(name)
            self._check_version(path, name, if_match)
            atomic_write_text(path, mission.to_json() + "\n")
            return self._entry(path)

    def delete(self, name: str, if_match: str | None) -> None:
        path = self._path(name)
        with self._lock:
            self._refuse_example(name)
            self._check_version(path, name, if_match)
            path.unlink()
            self._parsed.pop(path, None)

    def _check_version(self, path: Path, name: str, if_match: str | None) -> None:
        if not path.exists():
            raise NotFoundError(f"no mission named '{name}'")
        if if_match is None:
            raise PreconditionError(
                "send the mission's current version in If-Match (GET it for its ETag), "
                "so that another client's change is not overwritten",
                status_override=428,
            )
        current = version_of(path.read_bytes())
        if if_match.strip().strip('"') not in (current, "*"):
            raise PreconditionError(
                f"mission '{name}' changed since version {if_match}: it is now at {current}; "
                "GET it again and reapply your change"
            )
