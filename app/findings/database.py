"""One SQLite file with the run store's connection pattern: a writer shared under a lock,
readers each on a connection of their own from a pool (WAL lets them read while the
writer writes), every write committed when it happens (``synchronous=NORMAL``)."""

from __future__ import annotations

import contextlib
import os
import sqlite3
import threading
from collections.abc import Iterator
from pathlib import Path

from app.runs.store import sqlite_target


class Database:
    """The writer (``writing``) and a pool of readers (``reading``) of one database."""

    def __init__(self, url_or_path: str | os.PathLike[str], schema: str) -> None:
        target = sqlite_target(url_or_path)
        if target != ":memory:":
            Path(target).parent.mkdir(parents=True, exist_ok=True)
        self.location = target
        self.lock = threading.Lock()
        self._db = sqlite3.connect(target, check_same_thread=False)
        self._db.row_factory = sqlite3.Row
        self._pool_lock = threading.Lock()
        self._readers: list[sqlite3.Connection] = []
        self._idle: list[sqlite3.Connection] = []
        self._closed = False
        with self.lock:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.executescript(schema)
            self._db.commit()

    def close(self) -> None:
        with self._pool_lock:
            self._closed = True
            for reader in self._readers:
                reader.close()
            self._readers.clear()
            self._idle.clear()
        with self.lock:
            self._db.close()

    @contextlib.contextmanager
    def writing(self) -> Iterator[sqlite3.Connection]:
        """The writer, under its lock, in one transaction: committed, or rolled back."""
        with self.lock:
            try:
                yield self._db
                self._db.commit()
            except BaseException:
                self._db.rollback()
                raise

    @contextlib.contextmanager
    def reading(self) -> Iterator[sqlite3.Connection]:
        """An idle reader (a new one when all are busy); a memory database reads on the
        writer, under its lock."""
        if self.location == ":memory:":
            with self.lock:
                yield self._db
            return
        with self._pool_lock:
            if self._closed:
                raise sqlite3.ProgrammingError("the database is closed")
            reader = self._idle.pop() if self._idle else None
        if reader is None:
            reader = sqlite3.connect(self.location, check_same_thread=False)
            reader.row_factory = sqlite3.Row
            reader.execute("PRAGMA query_only=ON")
            with self._pool_lock:
                if self._closed:
                    reader.close()
                    raise sqlite3.ProgrammingError("the database is closed")
                self._readers.append(reader)
        try:
            yield reader
        finally:
            with self._pool_lock:
                if not self._closed:
                    self._idle.append(reader)
