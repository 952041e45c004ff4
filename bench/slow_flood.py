"""How long the emergency stop takes while a flood of slow clients holds connections.

    .venv/bin/python bench/slow_flood.py [--partial 1000] [--bodies 50] [--file-limit 1024]
                                         [--stops 20]

Starts the console as ``python -m app`` (the slow-request guards of app.http_guard) under
an open-file limit it cannot raise, opens ``--partial`` loopback connections that send
half their headers and ``--bodies`` that send a body's first byte (the issue's case:
1,100 of them made POST /estop fail 3 of 3 times at a 1,024-file limit), then sends
``--stops`` POST /api/v1/estop on fresh connections and prints each one's status and
the median and worst time. Also prints how many of the crowd the server had closed.
It is not a test: it asserts nothing (tests/app/api/test_slow_flood.py does).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.app.api.slow_clients import (  # noqa: E402
    PARTIAL_BODY,
    PARTIAL_HEADERS,
    close_all,
    closed_by_server,
    console_process,
    estop,
    open_slow,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--partial", type=int, default=1000)
    parser.add_argument("--bodies", type=int, default=50)
    parser.add_argument("--file-limit", type=int, default=1024)
    parser.add_argument("--stops", type=int, default=20)
    args = parser.parse_args()
    with (
        tempfile.TemporaryDirectory() as work,
        console_process(Path(work), file_limit=args.file_limit) as served,
    ):
        started = time.perf_counter()
        crowd = open_slow(served.port, args.partial, PARTIAL_HEADERS)
        crowd += open_slow(served.port, args.bodies, PARTIAL_BODY)
        print(
            f"flood: {len(crowd)} slow connections opened in "
            f"{time.perf_counter() - started:.1f} s (file limit {args.file_limit})"
        )
        results = []
        for _ in range(args.stops):
            try:
                results.append(estop(served.base_url))
            except Exception as exc:  # noqa: BLE001  (a bench reports every failure)
                results.append((0, float("nan")))
                print(f"  estop failed: {type(exc).__name__}: {exc}")
        times_ms = [t * 1000 for status, t in results if status == 202]
        answered = sum(1 for status, _ in results if status == 202)
        print(f"estop during the flood: {answered} of {len(results)} answered 202")
        if times_ms:
            print(f"  median {statistics.median(times_ms):.1f} ms, worst {max(times_ms):.1f} ms")
        closed = sum(1 for sock in crowd if closed_by_server(sock, 0.001) is not None)
        print(f"of the crowd, {closed} of {len(crowd)} connections had been closed by the server")
        close_all(crowd)


if __name__ == "__main__":
    main()
