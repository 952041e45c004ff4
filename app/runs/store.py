"""The run record: every run, its state changes, faults, captures and telemetry, in SQL.

SQLite by default (a file path, or a URL ``sqlite:///relative/path``,
``sqlite:////absolute/path``, ``sqlite://`` for memory). The SQL is plain (no engine
specific types), so another database could sit behind the same methods; only the
``sqlite`` scheme has a driver here.

Durability: WAL journal, and every write is committed when it happens, so a process that
dies loses nothing it recorded (``synchronous=NORMAL``: an operating-system crash or a power
cut may lose the last few transactions).

Connections: one writer, shared by the threads under a lock (the dispatcher's realtime
loop writes telemetry every tick); readers each on a connection of their own, taken from
a pool, so that a request reading a long run never holds the lock the loop waits for (WAL
lets readers and the writer work at once). A memory database has only the one connection.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sqlite3
import threading
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.errors import InvalidFieldError, NotFoundError
from app.json_safe import json_safe
from app.runs.models import ACTIVE_STATES, RunInfo, RunState, utc_now

SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS schema_info (version INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY,
    plan_id TEXT NOT NULL,
    mission_name TEXT NOT NULL,
    state TEXT NOT NULL,
    progress REAL NOT NULL DEFAULT 0,
    created_at TEXT NOT NULL,
    started_at TEXT,
    ended_at TEXT,
    reason TEXT,
    plan_summary TEXT NOT NULL,
    mission_json TEXT NOT NULL,
    defects TEXT NOT NULL,
    last_x_mm REAL,
    last_y_mm REAL
);
CREATE TABLE IF NOT EXISTS run_events (
    event_id INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id TEXT NOT NULL REFERENCES runs (run_id),
    at TEXT NOT NULL,
    t_s REAL,
    kind TEXT NOT NULL,
    message TEXT NOT NULL,
    data TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS run_events_by_run ON run_events (run_id, event_id);
CREATE TABLE IF NOT EXISTS run_telemetry (
    run_id TEXT NOT NULL REFERENCES runs (run_id),
    t_s REAL NOT NULL,
    phase TEXT NOT NULL,
    sample INTEGER,
    drive_state TEXT NOT NULL,
    x_mm REAL,
    y_mm REAL,
    target_x_mm REAL,
    target_y_mm REAL,
    l1_mm REAL,
    l2_mm REAL,
    l3_mm REAL,
    l4_mm REAL,
    l2_setpoint_mm REAL,
    l3_setpoint_mm REAL,
    t2_n REAL,
    t3_n REAL,
    following_error_l2_mm REAL,
    following_error_l3_mm REAL
);
CREATE INDEX IF NOT EXISTS run_telemetry_by_run ON run_telemetry (run_id, t_s);
CREATE TABLE IF NOT EXISTS run_captures (
    run_id TEXT NOT NULL REFERENCES runs (run_id),
    waypoint INTEGER NOT NULL,
    at TEXT NOT NULL,
    state TEXT NOT NULL,
    image TEXT,
    reason TEXT,
    data TEXT NOT NULL,
    PRIMARY KEY (run_id, waypoint)
);
-- issue 15: a run that continues a stopped one (app/runs/continuation.py); defect_sources
-- is a JSON list: for each defect of the new run, the waypoint of that defect in the old.
CREATE TABLE IF NOT EXISTS run_continuations (
    run_id TEXT PRIMARY KEY REFERENCES runs (run_id),
    continues TEXT NOT NULL UNIQUE REFERENCES runs (run_id),
    defect_sources TEXT NOT NULL,
    created_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS telemetry_decimated (
    run_id TEXT PRIMARY KEY REFERENCES runs (run_id),
    at TEXT NOT NULL,
    rate_hz REAL NOT NULL,
    rows_before INTEGER NOT NULL,
    rows_after INTEGER NOT NULL
);
"""

TELEMETRY_COLUMNS = (
    "t_s",
    "phase",
    "sample",
    "drive_state",
    "x_mm",
    "y_mm",
    "target_x_mm",
    "target_y_mm",
    "l1_mm",
    "l2_mm",
    "l3_mm",
    "l4_mm",
    "l2_setpoint_mm",
    "l3_setpoint_mm",
    "t2_n",
    "t3_n",
    "following_error_l2_mm",
    "following_error_l3_mm",
)

_RUN_COLUMNS = (
    "run_id, plan_id, mission_name, state, progress, created_at, started_at, ended_at, reason"
)


def sqlite_target(url_or_path: str | os.PathLike[str]) -> str:
    """The sqlite3 database argument for a path or a ``sqlite://`` URL."""
    if isinstance(url_or_path, os.PathLike):
        return os.fspath(url_or_path)
    text = str(url_or_path)
    if "://" not in text:
        return text
    scheme, rest = text.split("://", 1)
    if scheme != "sqlite":
        raise ValueError(
            f"unsupported database URL scheme {scheme!r}: this build stores runs in SQLite "
            "(sqlite:///relative/path, sqlite:////absolute/path or sqlite:// for memory)"
        )
    if rest in ("", "/", "/:memory:"):
        return ":memory:"
    if not rest.startswith("/"):
        raise ValueError(f"a sqlite URL needs three slashes before the path, got {text!r}")
    return rest[1:]


# Telemetry pages: a 10-minute run at 50 Hz is 30,000 rows (16 MB of JSON) in one answer.
TELEMETRY_PAGE_DEFAULT = 5_000
TELEMETRY_PAGE_MAX = 10_000


@dataclass(frozen=True)
class Retention:
    """How long a finished run keeps full-rate telemetry, the rate kept after, and how
    often that is checked (app/runs/retention.py)."""

    full_rate_s: float
    decimated_hz: float
    every_s: float


@dataclass(frozen=True)
class Decimation:
    """What one pruning pass did to one run's telemetry."""

    run_id: str
    rate_hz: float
    rows_before: int
    rows_after: int


def _dumps(value: Any) -> str:
    return json.dumps(json_safe(value), separators=(",", ":"), allow_nan=False)


class RunStore:
    """Runs, their events and telemetry, in one SQL database (see the module docstring)."""

    def __init__(
        self, url_or_path: str | os.PathLike[str], retention: Retention | None = None
    ) -> None:
        target = sqlite_target(url_or_path)
        if target != ":memory:":
            Path(target).parent.mkdir(parents=True, exist_ok=True)
        self.location = target
        self._lock = threading.Lock()
        self._db = sqlite3.connect(target, check_same_thread=False)
        self._db.row_factory = sqlite3.Row
        # Readers: as many as ever read at once (the request thread pool bounds that), under
        # a lock of their own: taking one never waits for the writer's commit.
        self._pool_lock = threading.Lock()
        self._readers: list[sqlite3.Connection] = []
        self._idle_readers: list[sqlite3.Connection] = []
        self._closed = False
        with self._lock:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute("PRAGMA foreign_keys=ON")
            self._db.executescript(_SCHEMA)
            if self._db.execute("SELECT COUNT(*) FROM schema_info").fetchone()[0] == 0:
                self._db.execute("INSERT INTO schema_info VALUES (?)", (SCHEMA_VERSION,))
            self._db.commit()
        self._pruner: Any = None
        if retention is not None:
            from app.runs.retention import TelemetryPruner  # it drives this class

            self._pruner = TelemetryPruner(self, retention)
            self._pruner.start()

    def close(self) -> None:
        if self._pruner is not None:
            self._pruner.stop()
        with self._pool_lock:
            self._closed = True
            for reader in self._readers:
                reader.close()
            self._readers.clear()
            self._idle_readers.clear()
        with self._lock:
            self._db.close()

    @contextlib.contextmanager
    def _reading(self) -> Iterator[sqlite3.Connection]:
        """A connection to read on: an idle reader (a new one when all are busy), or for a
        memory database the writer's, under its lock."""
        if self.location == ":memory:":
            with self._lock:
                yield self._db
            return
        with self._pool_lock:
            if self._closed:
                raise sqlite3.ProgrammingError("the run store is closed")
            reader = self._idle_readers.pop() if self._idle_readers else None
        if reader is None:
            reader = sqlite3.connect(self.location, check_same_thread=False)
            reader.row_factory = sqlite3.Row
            reader.execute("PRAGMA query_only=ON")
            with self._pool_lock:
                if self._closed:  # closed while this one opened: it would never be closed
                    reader.close()
                    raise sqlite3.ProgrammingError("the run store is closed")
                self._readers.append(reader)
        try:
            yield reader
        finally:
            with self._pool_lock:
                if not self._closed:
                    self._idle_readers.append(reader)

    # --- writing ---------------------------------------------------------------------

    def create_run(
        self,
        info: RunInfo,
        summary: dict[str, Any],
        mission_json: str,
        defects: list[dict[str, Any]],
        continues: tuple[str, list[int]] | None = None,
    ) -> None:
        """The run's row; with ``continues`` (the run it continues, and which of that run's
        waypoints each of its defects is) the link too, in the same transaction: a crash
        never leaves a continuation unlinked."""
        with self._lock:
            self._db.execute(
                f"INSERT INTO runs ({_RUN_COLUMNS}, plan_summary, mission_json, defects) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    info.run_id,
                    info.plan_id,
                    info.mission_name,
                    str(info.state),
                    info.progress,
                    info.created_at,
                    info.started_at,
                    info.ended_at,
                    info.reason,
                    _dumps(summary),
                    mission_json,
                    _dumps(defects),
                ),
            )
            if continues is not None:
                try:
                    self._db.execute(
                        "INSERT INTO run_continuations "
                        "(run_id, continues, defect_sources, created_at) VALUES (?, ?, ?, ?)",
                        (info.run_id, continues[0], _dumps(continues[1]), utc_now()),
                    )
                except sqlite3.IntegrityError:  # continued already: neither row is kept
                    self._db.rollback()
                    raise
            self._db.commit()

    def update_run(self, info: RunInfo) -> None:
        """Write the run's state, progress, times and reason."""
        with self._lock:
            self._db.execute(
                "UPDATE runs SET state = ?, progress = ?, started_at = ?, ended_at = ?, "
                "reason = ? WHERE run_id = ?",
                (
                    str(info.state),
                    info.progress,
                    info.started_at,
                    info.ended_at,
                    info.reason,
                    info.run_id,
                ),
            )
            self._db.commit()

    def add_event(
        self,
        run_id: str,
        kind: str,
        message: str,
        data: dict[str, Any] | None = None,
        t_s: float | None = None,
        at: str | None = None,
    ) -> None:
        with self._lock:
            self._db.execute(
                "INSERT INTO run_events (run_id, at, t_s, kind, message, data) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                (run_id, at or utc_now(), t_s, kind, message, _dumps(data or {})),
            )
            self._db.commit()

    def add_telemetry(
        self,
        run_id: str,
        rows: Sequence[Sequence[Any]],
        progress: float,
        last_position_mm: tuple[float, float] | None,
    ) -> None:
        """Append telemetry rows (TELEMETRY_COLUMNS order) and the run's progress, at once."""
        placeholders = ", ".join("?" * (len(TELEMETRY_COLUMNS) + 1))
        with self._lock:
            if rows:
                self._db.executemany(
                    f"INSERT INTO run_telemetry (run_id, {', '.join(TELEMETRY_COLUMNS)}) "
                    f"VALUES ({placeholders})",
                    [(run_id, *row) for row in rows],
                )
            if last_position_mm is None:
                self._db.execute(
                    "UPDATE runs SET progress = ? WHERE run_id = ?", (progress, run_id)
                )
            else:
                self._db.execute(
                    "UPDATE runs SET progress = ?, last_x_mm = ?, last_y_mm = ? WHERE run_id = ?",
                    (progress, *last_position_mm, run_id),
                )
            self._db.commit()

    # --- captures (the camera's pictures: app/runs/captures.py) -------------------------

    def put_capture(
        self,
        run_id: str,
        waypoint: int,
        state: str,
        data: dict[str, Any],
        image: str | None = None,
        reason: str | None = None,
    ) -> None:
        """Record (or update) the capture of a run's waypoint: pending, stored or failed."""
        with self._lock:
            self._db.execute(
                "INSERT OR REPLACE INTO run_captures (run_id, waypoint, at, state, image, "
                "reason, data) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (run_id, waypoint, utc_now(), state, image, reason, _dumps(data)),
            )
            self._db.commit()

    def fail_pending_captures(self, reason: str) -> int:
        """Mark the captures a stopped console left pending as failed, with ``reason``."""
        with self._lock:
            count = self._db.execute(
                "UPDATE run_captures SET state = 'failed', reason = ? WHERE state = 'pending'",
                (reason,),
            ).rowcount
            self._db.commit()
        return int(count)

    def captures(self, run_id: str) -> list[dict[str, Any]]:
        """The run's captures by waypoint: waypoint, at, state, image, reason, data."""
        with self._reading() as db:
            rows = db.execute(
                "SELECT waypoint, at, state, image, reason, data FROM run_captures "
                "WHERE run_id = ? ORDER BY waypoint",
                (run_id,),
            ).fetchall()
        return [{**dict(row), "data": json.loads(row["data"])} for row in rows]

    def decimate_telemetry(self, ended_before: str, rate_hz: float) -> list[Decimation]:
        """Replace the full-rate telemetry of runs that ended before ``ended_before`` (ISO
        8601 UTC, as ``utc_now``) by a decimated copy, once per run, and say what was done.

        Kept: per 1 / rate_hz of run time its first row and the row farthest off the planned
        path (so a report's worst path error stays what it was), and the run's last row.
        One transaction per run; nothing at all while a run is active, since the realtime
        loop writes its telemetry under the lock a long delete holds. Runs, events (state
        changes, faults, captures) are never touched.
        """
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be above 0, not {rate_hz}")
        active = [str(state) for state in ACTIVE_STATES]
        done: list[Decimation] = []
        while True:
            with self._lock:
                if self._db.execute(
                    f"SELECT 1 FROM runs WHERE state IN ({', '.join('?' * len(active))})", active
                ).fetchone():
                    return done  # a run is on: the next pass does the rest
                row = self._db.execute(
                    "SELECT run_id FROM runs WHERE ended_at IS NOT NULL AND ended_at < ? AND "
                    "run_id NOT IN (SELECT run_id FROM telemetry_decimated) "
                    "ORDER BY ended_at LIMIT 1",
                    (ended_before,),
                ).fetchone()
                if row is None:
                    return done
                done.append(self._decimate_run(row["run_id"], rate_hz))

    def _decimate_run(self, run_id: str, rate_hz: float) -> Decimation:
        """Under the writer lock: one run's rows, in one transaction."""
        db = self._db
        before = db.execute(
            "SELECT COUNT(*) FROM run_telemetry WHERE run_id = ?", (run_id,)
        ).fetchone()[0]
        bucket = "CAST(t_s * :hz AS INTEGER)"  # whole periods of run time (t_s >= 0)
        off_path = (
            "(x_mm - target_x_mm) * (x_mm - target_x_mm) + "
            "(y_mm - target_y_mm) * (y_mm - target_y_mm)"
        )
        # SQLite: a bare column next to MAX() comes from the row that has the maximum.
        keep = (
            f"SELECT MIN(rowid) FROM run_telemetry WHERE run_id = :run GROUP BY {bucket} "
            f"UNION SELECT rowid FROM (SELECT rowid, MAX({off_path}) FROM run_telemetry "
            "WHERE run_id = :run AND phase = 'mission' AND x_mm IS NOT NULL "
            f"AND target_x_mm IS NOT NULL GROUP BY {bucket}) "
            "UNION SELECT MAX(rowid) FROM run_telemetry WHERE run_id = :run"
        )
        try:
            db.execute(
                f"DELETE FROM run_telemetry WHERE run_id = :run AND rowid NOT IN ({keep})",
                {"run": run_id, "hz": rate_hz},
            )
            after = db.execute(
                "SELECT COUNT(*) FROM run_telemetry WHERE run_id = ?", (run_id,)
            ).fetchone()[0]
            db.execute(
                "INSERT INTO telemetry_decimated (run_id, at, rate_hz, rows_before, rows_after) "
                "VALUES (?, ?, ?, ?, ?)",
                (run_id, utc_now(), rate_hz, before, after),
            )
            db.commit()
        except BaseException:
            db.rollback()
            raise
        return Decimation(run_id, rate_hz, before, after)

    # --- continuations (issue 15) -------------------------------------------------------

    def continuation_links(self, run_ids: Sequence[str]) -> dict[str, dict[str, Any]]:
        """Per run id: ``continues``, ``continued_by`` (run ids or None) and
        ``defect_sources`` (of the run itself, when it continues one)."""
        ids = list(run_ids)
        out: dict[str, dict[str, Any]] = {
            r: {"continues": None, "continued_by": None, "defect_sources": None} for r in ids
        }
        if not ids:
            return out
        marks = ", ".join("?" * len(ids))
        with self._reading() as db:
            rows = db.execute(
                "SELECT run_id, continues, defect_sources FROM run_continuations "
                f"WHERE run_id IN ({marks}) OR continues IN ({marks})",
                ids + ids,
            ).fetchall()
        for row in rows:
            if row["run_id"] in out:
                out[row["run_id"]]["continues"] = row["continues"]
                out[row["run_id"]]["defect_sources"] = json.loads(row["defect_sources"])
            if row["continues"] in out:
                out[row["continues"]]["continued_by"] = row["run_id"]
        return out

    def has_active_run(self) -> bool:
        active = [str(state) for state in ACTIVE_STATES]
        with self._reading() as db:
            query = f"SELECT 1 FROM runs WHERE state IN ({', '.join('?' * len(active))})"
            return db.execute(query, active).fetchone() is not None

    def decimated(self, run_id: str) -> Decimation | None:
        """How the run's telemetry was decimated, or None while it is at full rate."""
        with self._reading() as db:
            row = db.execute(
                "SELECT rate_hz, rows_before, rows_after FROM telemetry_decimated WHERE run_id = ?",
                (run_id,),
            ).fetchone()
        if row is None:
            return None
        return Decimation(run_id, row["rate_hz"], row["rows_before"], row["rows_after"])

    def mark_interrupted(self) -> list[RunInfo]:
        """Runs left active by a process that died: interrupted, with their last position."""
        with self._lock:
            marks = ", ".join("?" * len(ACTIVE_STATES))
            rows = self._db.execute(
                f"SELECT {_RUN_COLUMNS}, last_x_mm, last_y_mm FROM runs WHERE state IN ({marks})",
                [str(s) for s in ACTIVE_STATES],
            ).fetchall()
            out = []
            for row in rows:
                last = self._db.execute(
                    "SELECT MAX(at) FROM run_events WHERE run_id = ?", (row["run_id"],)
                ).fetchone()[0]
                if row["last_x_mm"] is None:
                    where = "its position is unknown"
                    position = None
                else:
                    position = [row["last_x_mm"], row["last_y_mm"]]
                    where = f"last known position ({position[0]:.1f}, {position[1]:.1f}) mm"
                reason = (
                    f"the console stopped while the run was {row['state']} "
                    f"(last record {last or row['created_at']}); {where}"
                )
                now = utc_now()
                self._db.execute(
                    "UPDATE runs SET state = ?, ended_at = ?, reason = ? WHERE run_id = ?",
                    (str(RunState.INTERRUPTED), now, reason, row["run_id"]),
                )
                self._db.execute(
                    "INSERT INTO run_events (run_id, at, t_s, kind, message, data) "
                    "VALUES (?, ?, NULL, 'state', ?, ?)",
                    (
                        row["run_id"],
                        now,
                        reason,
                        _dumps(
                            {
                                "previous": row["state"],
                                "state": str(RunState.INTERRUPTED),
                                "last_position_mm": position,
                                "last_record_at": last,
                            }
                        ),
                    ),
                )
                out.append(row["run_id"])
            self._db.commit()
        return [self.get_run(run_id) for run_id in out]

    # --- reading ---------------------------------------------------------------------

    def get_run(self, run_id: str) -> RunInfo:
        with self._reading() as db:
            row = db.execute(
                f"SELECT {_RUN_COLUMNS} FROM runs WHERE run_id = ?", (run_id,)
            ).fetchone()
        if row is None:
            raise NotFoundError(f"no run {run_id!r}", run_id=run_id)
        return _info(row)

    def list_runs(self, limit: int = 50, offset: int = 0) -> list[RunInfo]:
        """Newest first."""
        with self._reading() as db:
            rows = db.execute(
                f"SELECT {_RUN_COLUMNS} FROM runs ORDER BY created_at DESC, rowid DESC "
                "LIMIT ? OFFSET ?",
                (max(0, int(limit)), max(0, int(offset))),
            ).fetchall()
        return [_info(row) for row in rows]

    def run_record(self, run_id: str) -> dict[str, Any]:
        """The plan summary, the mission as dispatched, the defects and the last position."""
        with self._reading() as db:
            row = db.execute(
                "SELECT plan_summary, mission_json, defects, last_x_mm, last_y_mm FROM runs "
                "WHERE run_id = ?",
                (run_id,),
            ).fetchone()
        if row is None:
            raise NotFoundError(f"no run {run_id!r}", run_id=run_id)
        last = None if row["last_x_mm"] is None else [row["last_x_mm"], row["last_y_mm"]]
        return {
            "plan_summary": json.loads(row["plan_summary"]),
            "mission": json.loads(row["mission_json"]),
            "defects": json.loads(row["defects"]),
            "last_position_mm": last,
        }

    def events(self, run_id: str, kinds: Iterable[str] | None = None) -> list[dict[str, Any]]:
        """The run's events, oldest first: seq, at, t_s, kind, message, data."""
        self.get_run(run_id)
        query = "SELECT event_id, at, t_s, kind, message, data FROM run_events WHERE run_id = ?"
        params: list[Any] = [run_id]
        if kinds is not None:
            wanted = list(kinds)
            query += f" AND kind IN ({', '.join('?' * len(wanted))})"
            params += wanted
        with self._reading() as db:
            rows = db.execute(query + " ORDER BY event_id", params).fetchall()
        return [
            {
                "seq": row["event_id"],
                "at": row["at"],
                "t_s": row["t_s"],
                "kind": row["kind"],
                "message": row["message"],
                "data": json.loads(row["data"]),
            }
            for row in rows
        ]

    def telemetry_page(
        self, run_id: str, limit: int = TELEMETRY_PAGE_DEFAULT, cursor: str | None = None
    ) -> tuple[list[dict[str, Any]], str | None]:
        """Up to ``limit`` rows after ``cursor``, oldest first, and the cursor of the next
        page (None after the last). A cursor is opaque to callers: the run time and row id
        of a page's last row, which walk the (run_id, t_s) index without a sort."""
        self.get_run(run_id)
        after_t_s, after_row = _after(cursor)
        if not 1 <= limit <= TELEMETRY_PAGE_MAX:
            raise InvalidFieldError(
                f"limit must be from 1 to {TELEMETRY_PAGE_MAX:,} rows, not {limit:,}",
                field="limit",
            )
        query = (
            f"SELECT rowid AS row_id, {', '.join(TELEMETRY_COLUMNS)} FROM run_telemetry "
            "WHERE run_id = ? AND (t_s, rowid) > (?, ?) ORDER BY t_s, rowid LIMIT ?"
        )
        with self._reading() as db:
            rows = [dict(r) for r in db.execute(query, (run_id, after_t_s, after_row, limit + 1))]
        more = len(rows) > limit
        rows = rows[:limit]
        next_cursor = f"{rows[-1]['t_s']!r}~{rows[-1]['row_id']}" if more else None
        for row in rows:
            del row["row_id"]
        return rows, next_cursor

    def telemetry(self, run_id: str, limit: int | None = None) -> list[dict[str, Any]]:
        """The run's decimated telemetry, oldest first (the first ``limit`` rows if given)."""
        self.get_run(run_id)
        query = f"SELECT {', '.join(TELEMETRY_COLUMNS)} FROM run_telemetry WHERE run_id = ? "
        query += "ORDER BY rowid"
        params: list[Any] = [run_id]
        if limit is not None:
            query += " LIMIT ?"
            params.append(int(limit))
        with self._reading() as db:
            rows = db.execute(query, params).fetchall()
        return [dict(row) for row in rows]


def _after(cursor: str | None) -> tuple[float, int]:
    """(t_s, rowid) a page starts after; the first page starts before every row."""
    if cursor is None:
        return -math.inf, 0
    t_s, _, row = cursor.partition("~")
    try:
        after = float(t_s), int(row)
    except ValueError:
        after = (math.nan, 0)
    if not math.isfinite(after[0]):
        raise InvalidFieldError(
            "cursor must be the next_cursor of a previous page, as given",
            field="cursor",
        )
    return after


def _info(row: sqlite3.Row) -> RunInfo:
    return RunInfo(
        run_id=row["run_id"],
        plan_id=row["plan_id"],
        mission_name=row["mission_name"],
        state=RunState(row["state"]),
        progress=float(row["progress"]),
        created_at=row["created_at"],
        started_at=row["started_at"],
        ended_at=row["ended_at"],
        reason=row["reason"],
    )
