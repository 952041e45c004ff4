"""Idempotency keys for POST /runs: a retried MES call never starts a second run.

Keys live in SQLite (WAL, committed before the response), so a retry after a
console restart is recognised too. A key reused with a different request is
refused rather than silently answered with the other request's run.
"""

from __future__ import annotations

import sqlite3
import threading
from datetime import UTC, datetime
from pathlib import Path

from app.errors import InvalidFieldError, KeyReusedError

MAX_KEY_LENGTH = 200


class IdempotencyStore:
    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute(
            "CREATE TABLE IF NOT EXISTS idempotency ("
            " key TEXT PRIMARY KEY, fingerprint TEXT NOT NULL, run_id TEXT NOT NULL,"
            " created_at TEXT NOT NULL)"
        )
        self.lock = threading.Lock()  # held by the caller across look-up, dispatch and save

    def close(self) -> None:
        self._db.close()

    @staticmethod
    def check_key(key: str) -> str:
        if not key or len(key) > MAX_KEY_LENGTH or not key.isprintable():
            raise InvalidFieldError(
                f"Idempotency-Key must be 1 to {MAX_KEY_LENGTH} printable characters",
                field="Idempotency-Key",
            )
        return key

    def find(self, key: str, fingerprint: str) -> str | None:
        """The run started under ``key``, or None; a different request under it is refused."""
        row = self._db.execute(
            "SELECT fingerprint, run_id FROM idempotency WHERE key = ?", (key,)
        ).fetchone()
        if row is None:
            return None
        if row[0] != fingerprint:
            raise KeyReusedError(
                "this Idempotency-Key was used for a different request (another plan or "
                "move_to_start); a new request needs a new key",
                field="Idempotency-Key",
            )
        return str(row[1])

    def save(self, key: str, fingerprint: str, run_id: str) -> None:
        self._db.execute(
            "INSERT INTO idempotency (key, fingerprint, run_id, created_at) VALUES (?, ?, ?, ?)",
            (key, fingerprint, run_id, datetime.now(UTC).isoformat()),
        )
