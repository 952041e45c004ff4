"""The long schemathesis run: tests/app/api/test_schemathesis.py with thousands of examples.

    .venv/bin/python bench/fuzz_api.py [EXAMPLES_PER_OPERATION] [--seed N]

Runs the same test as ``make test`` (same checks, same fresh app per operation) with the
fuzzing phase raised from 25 examples per operation to EXAMPLES_PER_OPERATION (default
2000), and prints docs/fuzz.md's table: requests per operation, the statuses they got,
failures, wall time. Memory is capped at 8 GB, so a request that would exhaust it shows
up as a failure instead of taking the machine down. Exit status 1 when anything failed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import resource
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest

TEST = "tests/app/api/test_schemathesis.py::test_api_conforms_to_its_schema"
MEMORY_CAP_BYTES = 8 * 1024**3


class Outcomes:
    """A pytest plugin: each operation's outcome and the first lines of its failure."""

    def __init__(self) -> None:
        self.failed: dict[str, str] = {}

    def pytest_runtest_logreport(self, report: Any) -> None:
        label = (report.head_line or "").partition("[")[2].rstrip("]")  # the nodeid has none
        if report.failed:
            text = str(report.longrepr)
            codes = sorted({line.strip() for line in text.splitlines() if " - ST" in line})
            self.failed[label] = "; ".join(codes) or text.splitlines()[-1][:200]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("examples", nargs="?", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=random.randrange(2**32))
    args = parser.parse_args()
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP_BYTES, MEMORY_CAP_BYTES))
    stats_file = Path(tempfile.mkstemp(suffix=".json")[1])
    os.environ["CDPR_FUZZ_EXAMPLES"] = str(args.examples)
    os.environ["CDPR_FUZZ_STATS"] = str(stats_file)
    outcomes = Outcomes()
    started = time.perf_counter()
    code = pytest.main(
        [TEST, "-q", "-p", "no:cacheprovider", f"--hypothesis-seed={args.seed}", "-o", "addopts="],
        plugins=[outcomes],
    )
    wall_s = time.perf_counter() - started
    statuses: dict[str, dict[str, int]] = json.loads(stats_file.read_text() or "{}")
    stats_file.unlink()

    print(f"\nschemathesis, {args.examples} fuzzed examples per operation, seed {args.seed}")
    print(f"{platform.python_implementation()} {platform.python_version()}, {os.cpu_count()} CPUs")
    print("\n| operation | requests | statuses | failures |\n|---|---:|---|---|")
    for label in sorted(set(statuses) | set(outcomes.failed)):
        seen = statuses.get(label, {})
        shown = ", ".join(f"{s}: {n}" for s, n in sorted(seen.items()))
        print(f"| {label} | {sum(seen.values())} | {shown} | {outcomes.failed.get(label, '')} |")
    total = sum(sum(seen.values()) for seen in statuses.values())
    print(
        f"\n{total} requests over {len(statuses)} operations in {wall_s:.0f} s; "
        f"{len(outcomes.failed)} operation(s) failed"
    )
    return 1 if code != 0 else 0


if __name__ == "__main__":
    sys.exit(main())
