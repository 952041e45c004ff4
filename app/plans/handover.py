"""A plan from the worker process to the console as raw arrays in a file, not one pickle.

A 5,000-waypoint plan is over 100 MB of arrays. Pickled whole it crossed the pipe as one
message that a worker killed mid-send left half written, and the reader waited forever.
Here the worker writes the arrays, raw, into a file the console named, and only then says
so in a few bytes on the pipe: a reply always means a complete file, and a worker that
dies before it replies leaves a file the console knows the name of and deletes.

Layout: an 8-byte little-endian length, then a pickle of the plan with its arrays emptied,
a list of (field, dtype, shape, offset) and what the worker already computed of the plan's
cached properties (its settle prediction: 11-17 ms of numpy that the console's interpreter
then never runs), then each array's bytes at its offset.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from cdpr_core import Plan

_ALIGN = 64  # each array starts on a cache line: the reader copies it in one piece
_DIR_PREFIX = "cdpr-plans-"


class HandoverError(Exception):
    """A result file that is missing or shorter than its own header says."""


def write_plan(plan: Plan, path: Path) -> None:
    """Write ``plan`` to a new file ``path`` (refused if it exists)."""
    arrays = {
        f.name: np.ascontiguousarray(value)
        for f in dataclasses.fields(plan)
        if isinstance(value := getattr(plan, f.name), np.ndarray)
    }
    empty: dict[str, Any] = {name: np.empty(0) for name in arrays}
    rest = dataclasses.replace(plan, **empty)
    fields = {f.name for f in dataclasses.fields(plan)}
    cached = {k: v for k, v in vars(plan).items() if k not in fields}  # cached_property values
    specs: list[tuple[str, str, tuple[int, ...], int]] = []
    header = pickle.dumps((rest, specs, cached))  # sized once to place the arrays after it
    offset = _aligned(8 + len(header) + 64 * len(arrays) + 4096)
    for name, array in arrays.items():
        specs.append((name, array.dtype.str, array.shape, offset))
        offset = _aligned(offset + array.nbytes)
    header = pickle.dumps((rest, specs, cached))
    if 8 + len(header) > specs[0][3]:
        raise HandoverError("the plan's header outgrew the room left for it")
    with path.open("xb") as out:
        out.write(len(header).to_bytes(8, "little"))
        out.write(header)
        for (_, _, _, start), array in zip(specs, arrays.values(), strict=True):
            out.seek(start)
            out.write(array.reshape(-1).view(np.uint8).data)


def read_plan(path: Path) -> Plan:
    """The plan in ``path``, each array in memory of its own; HandoverError if cut short."""
    try:
        with path.open("rb") as source:
            size = int.from_bytes(source.read(8), "little")
            rest, specs, cached = pickle.loads(source.read(size))
            arrays: dict[str, Any] = {}
            for name, dtype, shape, start in specs:
                array = np.empty(shape, dtype=np.dtype(dtype))
                source.seek(start)
                if source.readinto(array.reshape(-1).view(np.uint8).data) != array.nbytes:
                    raise HandoverError(f"the result file ends inside the array '{name}'")
                arrays[name] = array
    except (OSError, EOFError, pickle.UnpicklingError) as exc:
        raise HandoverError(f"the result file cannot be read: {exc}") from exc
    plan: Plan = dataclasses.replace(rest, **arrays)
    vars(plan).update(cached)  # what the worker computed of its cached properties
    return plan


def _aligned(offset: int) -> int:
    return -(-offset // _ALIGN) * _ALIGN


def result_folder() -> Path:
    """A new folder only this user can enter, for one console's result files; the folders
    of consoles that died without removing theirs are removed first."""
    base = Path(tempfile.gettempdir())
    for stale in base.glob(f"{_DIR_PREFIX}*-*"):
        pid = stale.name.removeprefix(_DIR_PREFIX).split("-", 1)[0]
        try:
            ours = stale.stat().st_uid == os.getuid()
        except FileNotFoundError:  # another console removed it meanwhile
            continue
        if ours and pid.isdigit() and not _running(int(pid)):
            shutil.rmtree(stale, ignore_errors=True)
    return Path(tempfile.mkdtemp(prefix=f"{_DIR_PREFIX}{os.getpid()}-", dir=base))


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True
