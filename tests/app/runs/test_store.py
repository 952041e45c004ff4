"""The run record: SQLite in WAL mode, safe across threads, interrupted runs found on start."""

from __future__ import annotations

import sqlite3
import threading
from pathlib import Path

import pytest

from app.errors import NotFoundError
from app.runs import RunInfo, RunState, RunStore
from app.runs.store import TELEMETRY_COLUMNS, sqlite_target


def _info(run_id: str, state: RunState = RunState.RUNNING, created: str = "2026-01-01") -> RunInfo:
    return RunInfo(run_id, "plan-1", "mission", state, 0.0, created, None, None, None)


def _create(store: RunStore, run_id: str, **kwargs) -> None:
    store.create_run(_info(run_id, **kwargs), {"plan_id": "plan-1"}, '{"name": "m"}', [])


@pytest.mark.parametrize(
    ("url", "target"),
    [
        ("sqlite:///data/runs.sqlite3", "data/runs.sqlite3"),
        ("sqlite:////var/lib/cdpr/runs.sqlite3", "/var/lib/cdpr/runs.sqlite3"),
        ("sqlite://", ":memory:"),
        ("runs.sqlite3", "runs.sqlite3"),
        (Path("a/b.sqlite3"), "a/b.sqlite3"),
    ],
)
def test_paths_and_urls_name_the_database(url, target) -> None:
    assert sqlite_target(url) == target


def test_other_databases_are_refused_in_words() -> None:
    with pytest.raises(ValueError, match="unsupported database URL scheme 'postgresql'"):
        sqlite_target("postgresql://db.example/runs")
    with pytest.raises(ValueError, match="three slashes"):
        sqlite_target("sqlite://relative.db")


def test_the_file_is_in_wal_mode_and_holds_what_was_written(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "runs.sqlite3"
    store = RunStore(f"sqlite:///{path}")
    _create(store, "r1")
    store.add_event("r1", "state", "started", {"value": float("nan")}, t_s=0.0)
    store.close()
    with sqlite3.connect(path) as raw:
        assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    reopened = RunStore(path)
    assert reopened.get_run("r1").state is RunState.RUNNING
    assert reopened.events("r1")[0]["data"] == {"value": None}  # JSON has no NaN
    reopened.close()


def test_unknown_runs_are_not_found(store: RunStore) -> None:
    with pytest.raises(NotFoundError, match="no run 'x'"):
        store.get_run("x")
    with pytest.raises(NotFoundError):
        store.events("x")
    with pytest.raises(NotFoundError):
        store.telemetry("x")


def test_newest_first_with_limit_and_offset(store: RunStore) -> None:
    for i, created in enumerate(["2026-01-01", "2026-01-03", "2026-01-02"]):
        _create(store, f"r{i}", created=created)
    assert [r.run_id for r in store.list_runs()] == ["r1", "r2", "r0"]
    assert [r.run_id for r in store.list_runs(limit=1, offset=1)] == ["r2"]


def test_threads_can_write_at_the_same_time(store: RunStore) -> None:
    _create(store, "r1")
    padding = [None] * (len(TELEMETRY_COLUMNS) - 4)

    def write(n: int) -> None:
        for i in range(50):
            store.add_event("r1", "info", f"{n}-{i}")
            row = [float(i), "mission", i, "operation_enabled", *padding]
            store.add_telemetry("r1", [row], 0.5, None)

    threads = [threading.Thread(target=write, args=(n,)) for n in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(store.events("r1")) == 400
    assert len(store.telemetry("r1")) == 400


def test_a_reader_mid_read_does_not_hold_up_the_writer(store: RunStore) -> None:
    """The realtime loop commits telemetry every tick: a request reading a long run must
    not make it wait. (The store's reader context is used directly to keep a read open.)"""
    _create(store, "r1")
    padding = [None] * (len(TELEMETRY_COLUMNS) - 4)
    rows = [[float(i), "mission", i, "operation_enabled", *padding] for i in range(500)]
    store.add_telemetry("r1", rows, 0.1, None)
    written = threading.Event()

    def write() -> None:
        store.add_telemetry("r1", rows[:1], 0.2, (1.0, 2.0))
        store.add_event("r1", "info", "written while a read was open")
        written.set()

    with store._reading() as db:  # a read transaction, open until its rows are consumed
        cursor = db.execute("SELECT t_s FROM run_telemetry WHERE run_id = ?", ("r1",))
        first = cursor.fetchmany(10)
        writer = threading.Thread(target=write)
        writer.start()
        assert written.wait(5), "the writer waited for a reader"
        rest = cursor.fetchall()
    writer.join()
    assert len(first) + len(rest) == 500  # the open read kept its snapshot
    assert len(store.telemetry("r1")) == 501  # a new read sees the commit at once
    assert store.events("r1")[-1]["message"] == "written while a read was open"


def test_reads_and_writes_at_once_lose_nothing(store: RunStore) -> None:
    _create(store, "r1")
    padding = [None] * (len(TELEMETRY_COLUMNS) - 4)
    seen: list[list[int]] = [[] for _ in range(4)]
    errors: list[BaseException] = []
    done = threading.Event()

    def write() -> None:
        for i in range(300):
            store.add_telemetry("r1", [[float(i), "mission", i, "operation_enabled", *padding]],
                                i / 300, None)  # fmt: skip
        done.set()

    def read(k: int) -> None:
        try:
            while not done.is_set():
                seen[k].append(len(store.telemetry("r1")))
                store.get_run("r1")
                store.list_runs()
        except BaseException as exc:  # noqa: BLE001  (asserted below)
            errors.append(exc)

    threads = [threading.Thread(target=read, args=(k,)) for k in range(4)]
    threads.append(threading.Thread(target=write))
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not errors
    assert len(store.telemetry("r1")) == 300
    for counts in seen:  # each reader only ever saw the record grow
        assert counts == sorted(counts)


def test_a_memory_store_reads_what_it_wrote() -> None:
    memory = RunStore("sqlite://")
    _create(memory, "r1")
    memory.add_event("r1", "info", "hello")
    assert memory.events("r1")[0]["message"] == "hello"
    assert memory.get_run("r1").run_id == "r1"
    memory.close()


def test_active_runs_left_by_a_dead_process_are_marked_interrupted(store: RunStore) -> None:
    _create(store, "moving")
    _create(store, "waiting", state=RunState.QUEUED)
    _create(store, "done", state=RunState.COMPLETED)
    row = [0.5, "mission", 10, "operation_enabled", 812.5, 1105.25]
    row += [None] * (len(TELEMETRY_COLUMNS) - len(row))
    store.add_telemetry("moving", [row], 0.25, (812.5, 1105.25))
    marked = {info.run_id: info for info in store.mark_interrupted()}
    assert set(marked) == {"moving", "waiting"}
    moving = store.get_run("moving")
    assert moving.state is RunState.INTERRUPTED and moving.ended_at is not None
    assert "was running" in moving.reason and "(812.5, 1105.2) mm" in moving.reason
    assert "position is unknown" in store.get_run("waiting").reason
    last = store.events("moving")[-1]
    assert last["data"]["last_position_mm"] == [812.5, 1105.25]
    assert store.get_run("done").state is RunState.COMPLETED
    assert store.mark_interrupted() == []


def test_a_continuation_is_stored_with_its_link_or_not_at_all(store: RunStore) -> None:
    _create(store, "first", state=RunState.FAULTED)
    info = _info("second")
    store.create_run(info, {"plan_id": "p"}, '{"name": "m"}', [], continues=("first", [2, 3]))
    links = store.continuation_links(["first", "second"])
    assert links["first"]["continued_by"] == "second"
    assert links["second"]["continues"] == "first" and links["second"]["defect_sources"] == [2, 3]
    with pytest.raises(sqlite3.IntegrityError):  # "first" was continued already
        store.create_run(_info("third"), {"plan_id": "p"}, '{"name": "m"}', [], ("first", [2]))
    with pytest.raises(NotFoundError):
        store.get_run("third")  # no run row left behind without its link
    assert store.continuation_links(["first"])["first"]["continued_by"] == "second"
