"""Reading and atomically writing the engine's JSON files."""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

from cdpr_core.errors import FieldProblem, MissionFileError

M = TypeVar("M", bound=BaseModel)


def problems_from_validation(error: ValidationError) -> list[FieldProblem]:
    """Turn pydantic's errors into field paths and reasons in words."""
    problems = []
    for item in error.errors(include_url=False):
        path = ".".join(str(part) for part in item["loc"])
        reason = item["msg"]
        if item["type"] == "finite_number":
            reason = "must be a finite number (NaN and infinity are refused)"
        problems.append(FieldProblem(path, reason))
    return problems


def read_model(model: type[M], path: str | os.PathLike[str]) -> M:
    """Parse a JSON file into ``model``; every failure is a MissionFileError naming the path."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MissionFileError(str(path), f"cannot read the file: {exc.strerror}") from exc
    if not raw.strip():
        raise MissionFileError(str(path), "the file is empty")
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        raise MissionFileError(str(path), problems_from_validation(exc)) from exc


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` so that a crash leaves either the old file or the new one, never half."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` so that a crash leaves either the old file or the new one, never half."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    # Created the way open() creates a file (0o666 less the umask), not mkstemp's 0o600, and
    # given the mode of the file it replaces: a save must not change who may read it.
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as handle:
            with contextlib.suppress(FileNotFoundError):
                os.fchmod(handle.fileno(), stat.S_IMODE(path.stat().st_mode))
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)  # make the rename itself durable
    finally:
        os.close(dir_fd)
