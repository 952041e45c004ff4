"""Slow clients cannot hold connections open, and cannot keep the emergency stop out.

The console runs as it is started in production (``python -m app``, app.http_guard) in a
subprocess. The flood is bounded (some hundreds of loopback connections) and every wait
is a bounded poll; how long the stop took during a flood is bench/slow_flood.py's.
"""

from __future__ import annotations

from pathlib import Path

import httpx

from .slow_clients import (
    PARTIAL_BODY,
    PARTIAL_HEADERS,
    close_all,
    closed_by_server,
    console_process,
    estop,
    open_slow,
)

HEADER_TIMEOUT_S = 2.0
BODY_TIMEOUT_S = 3.0
WAIT_S = 60.0  # bound on each wait for the server to act: generous on a shared machine


def test_the_estop_answers_during_a_flood_over_the_file_limit(tmp_path: Path) -> None:
    # The case: more slow connections than the process may open files. The
    # timeouts are long here, so only the bound on waiting connections can let it in.
    with console_process(
        tmp_path, file_limit=512, header_timeout_s="600", body_timeout_s="600"
    ) as served:
        crowd = open_slow(served.port, 550, PARTIAL_HEADERS)
        crowd += open_slow(served.port, 50, PARTIAL_BODY)
        try:
            status, _ = estop(served.base_url)
            assert status == 202, served.log()
            # the oldest of the crowd gave way to the newcomers
            assert closed_by_server(crowd[0], WAIT_S) is not None
            assert httpx.get(served.base_url + "/api/v1/health", timeout=10).status_code == 200
        finally:
            close_all(crowd)


def test_a_connection_that_never_finishes_its_headers_is_closed(tmp_path: Path) -> None:
    with console_process(tmp_path, header_timeout_s=str(HEADER_TIMEOUT_S)) as served:
        (partial,) = open_slow(served.port, 1, PARTIAL_HEADERS)
        try:
            assert closed_by_server(partial, WAIT_S) == b""  # closed, nothing answered
        finally:
            partial.close()


def test_a_body_that_never_arrives_gets_408_and_a_close(tmp_path: Path) -> None:
    with console_process(tmp_path, body_timeout_s=str(BODY_TIMEOUT_S)) as served:
        (trickle,) = open_slow(served.port, 1, PARTIAL_BODY)
        try:
            answer = closed_by_server(trickle, WAIT_S)
            assert answer is not None and answer.startswith(b"HTTP/1.1 408"), answer
            assert b"did not arrive within 3 s" in answer
        finally:
            trickle.close()
        # the server is fine afterwards, and its log holds no traceback
        status, _ = estop(served.base_url)
        assert status == 202
        assert "Traceback" not in served.log(), served.log()


def test_past_the_cap_the_oldest_waiting_connections_give_way(tmp_path: Path) -> None:
    with console_process(tmp_path, max_waiting_connections="20") as served:
        crowd = open_slow(served.port, 60, PARTIAL_HEADERS)
        try:
            # long before their header deadline (10 s): 40 of 60 over the cap of 20
            assert all(closed_by_server(sock, WAIT_S) is not None for sock in crowd[:40])
            status, _ = estop(served.base_url)
            assert status == 202
        finally:
            close_all(crowd)


def test_a_flood_of_trickled_bodies_cannot_fill_every_connection(tmp_path: Path) -> None:
    # Headers complete, bodies never: past max_connections the oldest such gives way too.
    with console_process(tmp_path, max_connections="20", body_timeout_s="600") as served:
        crowd = open_slow(served.port, 40, PARTIAL_BODY)
        try:
            status, _ = estop(served.base_url)
            assert status == 202, served.log()
            assert closed_by_server(crowd[0], WAIT_S) is not None
        finally:
            close_all(crowd)
