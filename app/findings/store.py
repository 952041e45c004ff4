"""Findings, their append-only audit, who dispatched each run, and who did what.

Its own SQLite file (``data_dir/findings.sqlite3``) beside the run database: the run
database's writer lock is the one the realtime loop takes every tick, and an inspector
typing notes must never hold it. A finding therefore carries copies of what the history
filters on (wall, tube, elevation, work order, inspection time), taken from the run's
report when it is written.

Tables:
- ``findings``: one row per (run, waypoint), the current finding;
- ``finding_audit``: every change, who, when, the old and the new value (JSON);
  triggers refuse UPDATE and DELETE, so it is append-only in the database itself;
- ``run_meta``: who dispatched a run and its work order;
- ``actions``: every other recorded write (missions, runs, estops, station moves) with
  the name of whoever did it; append-only too.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
from dataclasses import dataclass
from typing import Any

from app.errors import AppError, PreconditionError
from app.findings.database import Database
from app.runs.models import utc_now

# Two findings are at the same place when wall, tube and this band of elevation agree:
# a defect found again at the next outage is within a few mm of its last position.
PLACE_BAND_MM = 100.0

_SCHEMA = """
CREATE TABLE IF NOT EXISTS findings (
    run_id TEXT NOT NULL,
    waypoint INTEGER NOT NULL,
    kind TEXT NOT NULL,
    severity TEXT NOT NULL,
    note TEXT NOT NULL,
    measured_size_mm REAL,
    mission_name TEXT NOT NULL,
    work_order TEXT,
    label TEXT,
    wall TEXT,
    tube INTEGER,
    across_mm REAL,
    elevation_mm REAL,
    elevation_band INTEGER,
    latest INTEGER NOT NULL DEFAULT 1,
    inspected_at TEXT NOT NULL,
    capture_url TEXT,
    created_at TEXT NOT NULL,
    created_by TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    updated_by TEXT NOT NULL,
    etag TEXT NOT NULL,
    PRIMARY KEY (run_id, waypoint)
);
CREATE INDEX IF NOT EXISTS findings_by_time ON findings (inspected_at);
CREATE INDEX IF NOT EXISTS findings_by_place ON findings (wall, tube, elevation_mm);
CREATE INDEX IF NOT EXISTS findings_by_wall ON findings (wall, inspected_at);
CREATE INDEX IF NOT EXISTS findings_by_kind ON findings (kind, inspected_at);
CREATE INDEX IF NOT EXISTS findings_by_severity ON findings (severity, inspected_at);
CREATE INDEX IF NOT EXISTS findings_by_work_order ON findings (work_order, inspected_at);
CREATE INDEX IF NOT EXISTS findings_latest ON findings (latest, wall, tube, inspected_at);
CREATE INDEX IF NOT EXISTS findings_at_place ON findings (wall, tube, elevation_band, inspected_at);
CREATE TABLE IF NOT EXISTS finding_audit (
    audit_id INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id TEXT NOT NULL,
    waypoint INTEGER NOT NULL,
    at TEXT NOT NULL,
    who TEXT NOT NULL,
    old TEXT,
    new TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS finding_audit_by_defect ON finding_audit (run_id, waypoint, audit_id);
CREATE TRIGGER IF NOT EXISTS finding_audit_no_update BEFORE UPDATE ON finding_audit
BEGIN SELECT RAISE(ABORT, 'the finding audit is append-only'); END;
CREATE TRIGGER IF NOT EXISTS finding_audit_no_delete BEFORE DELETE ON finding_audit
BEGIN SELECT RAISE(ABORT, 'the finding audit is append-only'); END;
CREATE TABLE IF NOT EXISTS run_meta (
    run_id TEXT PRIMARY KEY,
    started_by TEXT NOT NULL,
    work_order TEXT,
    at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS actions (
    action_id INTEGER PRIMARY KEY AUTOINCREMENT,
    at TEXT NOT NULL,
    who TEXT NOT NULL,
    action TEXT NOT NULL,
    subject TEXT NOT NULL,
    data TEXT NOT NULL
);
CREATE TRIGGER IF NOT EXISTS actions_no_update BEFORE UPDATE ON actions
BEGIN SELECT RAISE(ABORT, 'the action log is append-only'); END;
CREATE TRIGGER IF NOT EXISTS actions_no_delete BEFORE DELETE ON actions
BEGIN SELECT RAISE(ABORT, 'the action log is append-only'); END;
"""

# What a finding's value is (the audit's old and new, the ETag's input).
VALUE_FIELDS = ("kind", "severity", "note", "measured_size_mm")
# Where and when it was found: copied from the run's report when written.
CONTEXT_FIELDS = (
    "mission_name",
    "work_order",
    "label",
    "wall",
    "tube",
    "across_mm",
    "elevation_mm",
    "inspected_at",
    "capture_url",
)
_COLUMNS = (
    "run_id",
    "waypoint",
    *VALUE_FIELDS,
    *CONTEXT_FIELDS,
    "created_at",
    "created_by",
    "updated_at",
    "updated_by",
    "etag",
)
PAGE_MAX = 500


class InvertedRangeError(AppError):
    """A filter whose lower bound is above its upper one (JSON Schema cannot say this)."""

    status = 422
    title = "Inverted range"


@dataclass(frozen=True)
class FindingFilter:
    """What ``GET /findings`` narrows by; every bound is inclusive, None means any."""

    wall: str | None = None
    tube_min: int | None = None
    tube_max: int | None = None
    elevation_min_mm: float | None = None
    elevation_max_mm: float | None = None
    kinds: tuple[str, ...] = ()
    severities: tuple[str, ...] = ()
    since: str | None = None  # ISO date or time: inspected at or after
    until: str | None = None  # ISO time: inspected before (the day after an inclusive date)
    work_order: str | None = None
    run_id: str | None = None
    latest_per_place: bool = False

    def check(self) -> None:
        """An inverted range is refused, naming both ends."""
        for low, high, lo_name, hi_name in (
            (self.tube_min, self.tube_max, "tube_min", "tube_max"),
            (self.elevation_min_mm, self.elevation_max_mm, "elevation_min_mm", "elevation_max_mm"),
            (self.since, self.until, "since", "until"),
        ):
            if low is not None and high is not None and low > high:  # type: ignore[operator]
                words = f"{lo_name} ({low}) is after {hi_name} ({high}): the range is inverted"
                raise InvertedRangeError(
                    words, errors=[{"field": name, "reason": words} for name in (lo_name, hi_name)]
                )

    def where(self) -> tuple[str, list[Any]]:
        clauses: list[str] = []
        params: list[Any] = []
        for column, op, value in (
            ("wall", "=", self.wall),
            ("tube", ">=", self.tube_min),
            ("tube", "<=", self.tube_max),
            ("elevation_mm", ">=", self.elevation_min_mm),
            ("elevation_mm", "<=", self.elevation_max_mm),
            ("inspected_at", ">=", self.since),
            ("inspected_at", "<", self.until),
            ("work_order", "=", self.work_order),
            ("run_id", "=", self.run_id),
        ):
            if value is not None:
                clauses.append(f"{column} {op} ?")
                params.append(value)
        for column, values in (("kind", self.kinds), ("severity", self.severities)):
            if values:
                clauses.append(f"{column} IN ({', '.join('?' * len(values))})")
                params.extend(values)
        return (" WHERE " + " AND ".join(clauses)) if clauses else "", params


def etag_of(finding: dict[str, Any]) -> str:
    """A content hash of the finding as written (value, context, who and when)."""
    body = {k: finding[k] for k in _COLUMNS if k != "etag"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


def _band(elevation_mm: float | None) -> int | None:
    return None if elevation_mm is None else round(elevation_mm / PLACE_BAND_MM)


class FindingStore:
    """Findings and the records of who did what, in one SQLite file (module docstring)."""

    def __init__(self, url_or_path: str | os.PathLike[str]) -> None:
        self._db = Database(url_or_path, _SCHEMA)

    def close(self) -> None:
        self._db.close()

    # --- findings --------------------------------------------------------------------

    def get(self, run_id: str, waypoint: int) -> dict[str, Any] | None:
        with self._db.reading() as db:
            row = db.execute(
                f"SELECT {', '.join(_COLUMNS)} FROM findings WHERE run_id = ? AND waypoint = ?",
                (run_id, waypoint),
            ).fetchone()
        return None if row is None else dict(row)

    def for_run(self, run_id: str) -> dict[int, dict[str, Any]]:
        with self._db.reading() as db:
            rows = db.execute(
                f"SELECT {', '.join(_COLUMNS)} FROM findings WHERE run_id = ?", (run_id,)
            ).fetchall()
        return {row["waypoint"]: dict(row) for row in rows}

    def put(
        self,
        run_id: str,
        waypoint: int,
        value: dict[str, Any],
        context: dict[str, Any],
        who: str,
        *,
        if_match: str | None,
        if_none_match: str | None,
    ) -> tuple[dict[str, Any], bool]:
        """Write the finding of one defect; (the finding, whether it is new).

        The first write takes ``If-None-Match: *`` or no precondition, every later one
        ``If-Match`` with the current ETag (412 when stale, 428 when missing). The audit
        row goes in the same transaction as the change.
        """
        now = utc_now()
        with self._db.writing() as db:
            row = db.execute(
                f"SELECT {', '.join(_COLUMNS)} FROM findings WHERE run_id = ? AND waypoint = ?",
                (run_id, waypoint),
            ).fetchone()
            old = None if row is None else dict(row)
            _check_preconditions(old, run_id, waypoint, if_match, if_none_match)
            new: dict[str, Any] = {
                "run_id": run_id,
                "waypoint": waypoint,
                **{k: value.get(k) for k in VALUE_FIELDS},
                **{k: context.get(k) for k in CONTEXT_FIELDS},
                "created_at": now if old is None else old["created_at"],
                "created_by": who if old is None else old["created_by"],
                "updated_at": now,
                "updated_by": who,
            }
            new["etag"] = etag_of(new)
            latest = _flag_latest(db, new)
            columns = [*_COLUMNS, "elevation_band", "latest"]
            db.execute(
                f"INSERT OR REPLACE INTO findings ({', '.join(columns)}) "
                f"VALUES ({', '.join('?' * len(columns))})",
                [new[c] for c in _COLUMNS] + [_band(new["elevation_mm"]), latest],
            )
            db.execute(
                "INSERT INTO finding_audit (run_id, waypoint, at, who, old, new) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                (
                    run_id,
                    waypoint,
                    now,
                    who,
                    None if old is None else _value_json(old),
                    _value_json(new),
                ),
            )
        return new, old is None

    def history(self, run_id: str, waypoint: int) -> list[dict[str, Any]]:
        """Every change of one defect's finding, oldest first."""
        with self._db.reading() as db:
            rows = db.execute(
                "SELECT audit_id, at, who, old, new FROM finding_audit "
                "WHERE run_id = ? AND waypoint = ? ORDER BY audit_id",
                (run_id, waypoint),
            ).fetchall()
        return [
            {
                "seq": row["audit_id"],
                "at": row["at"],
                "who": row["who"],
                "old": None if row["old"] is None else json.loads(row["old"]),
                "new": json.loads(row["new"]),
            }
            for row in rows
        ]

    def search(
        self, where: FindingFilter, limit: int = 50, offset: int = 0
    ) -> tuple[list[dict[str, Any]], bool]:
        """A page of findings, newest inspection first, and whether more follow."""
        where.check()
        clause, params = where.where()
        columns = ", ".join(_COLUMNS)
        if where.latest_per_place and where.since is None and where.until is None:
            # The newest finding of each place is flagged when written: no window needed.
            clause = (clause + " AND" if clause else " WHERE") + " latest = 1"
            query = (
                f"SELECT {columns} FROM findings{clause} "
                "ORDER BY inspected_at DESC, rowid DESC LIMIT ? OFFSET ?"
            )
        elif where.latest_per_place:  # the newest of each place within the dates asked
            query = (
                f"SELECT {columns} FROM (SELECT {columns}, ROW_NUMBER() OVER (PARTITION BY "
                "wall, tube, elevation_band ORDER BY inspected_at DESC, rowid DESC) AS nth, "
                f"rowid AS rid FROM findings{clause}) WHERE nth = 1 "
                "ORDER BY inspected_at DESC, rid DESC LIMIT ? OFFSET ?"
            )
        else:
            query = (
                f"SELECT {columns} FROM findings{clause} "
                "ORDER BY inspected_at DESC, rowid DESC LIMIT ? OFFSET ?"
            )
        with self._db.reading() as db:
            rows = db.execute(query, [*params, limit + 1, offset]).fetchall()
        found = [dict(row) for row in rows]
        return found[:limit], len(found) > limit

    def previous_at_place(
        self, wall: str, tube: int, elevation_mm: float, before: str, not_run: str
    ) -> dict[str, Any] | None:
        """The latest finding at the same place inspected before ``before``, of another run."""
        with self._db.reading() as db:
            row = db.execute(
                f"SELECT {', '.join(_COLUMNS)} FROM findings WHERE wall = ? AND tube = ? "
                "AND elevation_band = ? AND inspected_at < ? AND run_id != ? "
                "ORDER BY inspected_at DESC, rowid DESC LIMIT 1",
                (wall, tube, _band(elevation_mm), before, not_run),
            ).fetchone()
        return None if row is None else dict(row)

    def insert_many(self, findings: list[dict[str, Any]]) -> None:
        """Store generated findings as they are (the bench's 100,000), without audit rows."""
        columns = [*_COLUMNS, "elevation_band"]
        with self._db.writing() as db:
            db.executemany(
                f"INSERT INTO findings ({', '.join(columns)}) "
                f"VALUES ({', '.join('?' * len(columns))})",
                [[f[c] for c in _COLUMNS] + [_band(f["elevation_mm"])] for f in findings],
            )
            db.execute(
                "UPDATE findings SET latest = (inspected_at = (SELECT MAX(g.inspected_at) "
                "FROM findings g WHERE g.wall = findings.wall AND g.tube = findings.tube AND "
                "g.elevation_band = findings.elevation_band)) WHERE wall IS NOT NULL"
            )
            db.execute("ANALYZE")

    # --- who dispatched a run, and who did what ---------------------------------------

    def record_run(self, run_id: str, started_by: str, work_order: str | None) -> None:
        with self._db.writing() as db:
            db.execute(
                "INSERT OR IGNORE INTO run_meta (run_id, started_by, work_order, at) "
                "VALUES (?, ?, ?, ?)",
                (run_id, started_by, work_order, utc_now()),
            )

    def run_meta(self, run_id: str) -> dict[str, Any] | None:
        with self._db.reading() as db:
            row = db.execute(
                "SELECT started_by, work_order, at FROM run_meta WHERE run_id = ?", (run_id,)
            ).fetchone()
        return None if row is None else dict(row)

    def record_action(
        self, who: str, action: str, subject: str, data: dict[str, Any] | None = None
    ) -> None:
        """One write someone did: 'mission.create', 'run.abort', 'estop', 'station.move'..."""
        with self._db.writing() as db:
            db.execute(
                "INSERT INTO actions (at, who, action, subject, data) VALUES (?, ?, ?, ?, ?)",
                (utc_now(), who, action, subject, json.dumps(data or {}, sort_keys=True)),
            )

    def actions(self, limit: int = 100, offset: int = 0) -> list[dict[str, Any]]:
        """Recorded writes, newest first."""
        with self._db.reading() as db:
            rows = db.execute(
                "SELECT action_id, at, who, action, subject, data FROM actions "
                "ORDER BY action_id DESC LIMIT ? OFFSET ?",
                (limit, offset),
            ).fetchall()
        return [{**dict(row), "data": json.loads(row["data"])} for row in rows]


def _flag_latest(db: sqlite3.Connection, new: dict[str, Any]) -> int:
    """1 when ``new`` is the newest finding at its place (its elders then lose the flag)."""
    if new["wall"] is None or new["tube"] is None or new["elevation_mm"] is None:
        return 1
    place = (new["wall"], new["tube"], _band(new["elevation_mm"]), new["run_id"], new["waypoint"])
    others = "wall = ? AND tube = ? AND elevation_band = ? AND NOT (run_id = ? AND waypoint = ?)"
    newest = db.execute(f"SELECT MAX(inspected_at) FROM findings WHERE {others}", place)
    newest_at = newest.fetchone()[0]
    if newest_at is not None and newest_at > new["inspected_at"]:
        return 0
    db.execute(f"UPDATE findings SET latest = 0 WHERE latest = 1 AND {others}", place)
    return 1


def _value_json(finding: dict[str, Any]) -> str:
    return json.dumps({k: finding[k] for k in VALUE_FIELDS}, sort_keys=True)


def _check_preconditions(
    old: dict[str, Any] | None,
    run_id: str,
    waypoint: int,
    if_match: str | None,
    if_none_match: str | None,
) -> None:
    where = f"waypoint {waypoint} of run {run_id}"
    if old is None:
        if if_match is not None:
            raise PreconditionError(
                f"{where} has no finding yet, so If-Match {if_match} cannot match: send the "
                "first finding with 'If-None-Match: *' or without a precondition"
            )
        return  # If-None-Match: * (or any list of ETags) holds: there is none
    # RFC 9110: If-None-Match fails when there is a current one ('*') or it is listed.
    if if_none_match is not None and (
        if_none_match.strip() == "*" or old["etag"] in _etags(if_none_match)
    ):
        raise PreconditionError(
            f'{where} already has a finding (ETag "{old["etag"]}", by {old["updated_by"]} '
            f"at {old['updated_at']}): change it with If-Match and that ETag"
        )
    if if_match is None:
        raise PreconditionError(
            f"{where} already has a finding: send If-Match with its ETag (GET it first) so "
            "nobody's change is lost",
            status_override=428,
        )
    if old["etag"] not in _etags(if_match):  # "*" is not enough: the ETag itself
        raise PreconditionError(
            f"{where} was changed by {old['updated_by']} at {old['updated_at']} (ETag "
            f'"{old["etag"]}"), after the version you sent ({if_match}): GET it, then send '
            "your change again"
        )


def _etags(header: str) -> set[str]:
    """The entity tags of an If-Match or If-None-Match list ('"a", W/"b"'), unquoted."""
    return {tag.strip().removeprefix("W/").strip('"') for tag in header.split(",")}
