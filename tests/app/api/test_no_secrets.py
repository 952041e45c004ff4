"""No token in the logs, in responses, or in the repository.

The console runs under a real uvicorn (its request lines are logs too) with configured
tokens; the test uses the API the ways a client would, right and wrong: bearer headers,
failed logins with near-miss tokens, the login cookie, the telemetry WebSocket with its
token in a header and in the query. Every log record of every logger and every response
body and header is then searched for the tokens. One place carries a token by design:
the Set-Cookie of a successful POST /login (http-only: the cookie is the session).
"""

from __future__ import annotations

import logging
import os
import secrets
import stat
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import httpx2
import pytest
from fastapi.testclient import TestClient
from uvicorn.logging import AccessFormatter, DefaultFormatter
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from app.api.security_headers import RedactTokens
from app.main import create_app
from app.settings import Settings

from .conftest import ROOT, serving

OPERATOR = "op-" + secrets.token_urlsafe(18)
VIEWER = "view-" + secrets.token_urlsafe(18)
CLIENT_LOGGERS = ("websockets.client", "httpx", "httpcore")
NEAR_MISSES = [OPERATOR[:-1], OPERATOR + "x", OPERATOR.upper(), " " + OPERATOR + " x"]


@pytest.fixture
def served(settings: Settings) -> Iterator[str]:
    settings = settings.model_copy(
        # many near misses on purpose: not slowed down here (test_auth_throttle.py is for that)
        update={
            "api_tokens": {OPERATOR: "operator", VIEWER: "viewer"},
            "auth_failures_allowed": 100,
        }
    )
    # log_config=None: records propagate to the root logger, where caplog sees them
    with serving(create_app(settings), log_config=None, log_level="debug") as port:
        yield f"127.0.0.1:{port}"


def _exercise(host: str) -> list[httpx2.Response]:
    """The API, the way clients use it and misuse it; every response."""
    seen: list[httpx2.Response] = []
    bearer = {"Authorization": f"Bearer {OPERATOR}"}
    with httpx2.Client(base_url=f"http://{host}", timeout=30) as http:
        seen += [http.get("/api/v1/robot", headers=bearer)]
        seen += [http.get("/api/v1/missions", headers={"Authorization": f"Bearer {VIEWER}"})]
        seen += [http.post("/api/v1/plans", json={"mission_name": "paper_example"}, headers=bearer)]
        seen += [http.post("/api/v1/drive/enable", headers={"Authorization": f"Bearer {VIEWER}"})]
        for miss in NEAR_MISSES:
            seen += [http.post("/login", json={"token": miss})]
            seen += [http.get("/api/v1/robot", headers={"Authorization": f"Bearer {miss}"})]
            seen += [http.get("/api/v1/robot", params={"token": miss})]
        seen += [http.get("/api/v1/robot", params={"token": OPERATOR})]  # not accepted; logged?
        login = http.post("/login", json={"token": OPERATOR})
        assert login.status_code == 200 and OPERATOR in login.headers["set-cookie"]
        del login.headers["set-cookie"]  # the one place the token goes, by design
        seen += [login]
        seen += [http.get("/session"), http.get("/api/v1/runs"), http.post("/logout")]
    for url, headers in [
        (f"ws://{host}/api/v1/telemetry?token={OPERATOR}", {}),
        (f"ws://{host}/api/v1/telemetry", {"Authorization": f"Bearer {VIEWER}"}),
    ]:
        with connect(url, additional_headers=headers, open_timeout=10) as telemetry:
            assert '"sent_at_s"' in str(telemetry.recv(timeout=10))
    for miss in NEAR_MISSES[:2]:
        with pytest.raises(InvalidStatus):
            connect(f"ws://{host}/api/v1/telemetry?token={miss}", open_timeout=10)
    return seen


def test_no_token_in_logs_or_responses(served: str, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.DEBUG):
        responses = _exercise(served)
        time.sleep(0.2)  # the server thread logs a request line after it answers
    logged = "\n".join(  # the server's records; this test's own clients log what they send
        r.getMessage() for r in caplog.records if not r.name.startswith(CLIENT_LOGGERS)
    )
    assert "/api/v1/telemetry" in logged and "/login" in logged  # the request lines are here
    for secret in [OPERATOR, VIEWER, *NEAR_MISSES]:
        assert secret.strip() not in logged, f"a token is in the logs:\n{logged}"
        for response in responses:
            assert secret.strip() not in response.text, (response.request.url, response.text)
            assert secret.strip() not in str(response.headers), response.request.url
    assert "token=[redacted]" in logged
    # Through uvicorn's own formatters too, as its console handler writes them: a redacted
    # request line must still format (it once became a "Logging error" traceback).
    access = AccessFormatter('%(client_addr)s - "%(request_line)s" %(status_code)s')
    lines = [
        (access if r.name == "uvicorn.access" else DefaultFormatter("%(message)s")).format(r)
        for r in caplog.records
        if r.name.startswith("uvicorn")
    ]
    assert any("token=[redacted]" in line for line in lines)
    assert not any(secret.strip() in line for line in lines for secret in [OPERATOR, VIEWER])


def test_a_redacted_access_line_keeps_the_fields_uvicorn_formats() -> None:
    record = logging.LogRecord(
        "uvicorn.access", logging.INFO, __file__, 1, '%s - "%s %s HTTP/%s" %d',
        ("127.0.0.1:5123", "GET", f"/api/v1/telemetry?token={OPERATOR}&x=1", "1.1", 101),
        None,
    )  # fmt: skip
    assert RedactTokens().filter(record)
    line = AccessFormatter('%(client_addr)s - "%(request_line)s" %(status_code)s').format(record)
    assert line.startswith('127.0.0.1:5123 - "GET /api/v1/telemetry?token=[redacted]&x=1 HTTP/1.1')
    assert OPERATOR not in line


def test_the_generated_token_file_is_owner_only(settings: Settings, tmp_path: Path) -> None:
    generated = settings.model_copy(update={"api_tokens": {}, "data_dir": tmp_path / "fresh"})
    with TestClient(create_app(generated)):
        token_file = tmp_path / "fresh" / "api_token"
        assert stat.S_IMODE(os.stat(token_file).st_mode) == 0o600
    token_file.chmod(0o644)  # loosened by hand: the next start tightens it again
    with TestClient(create_app(generated)):
        assert stat.S_IMODE(os.stat(token_file).st_mode) == 0o600


def test_the_repository_holds_no_token() -> None:
    """No token file, database or data folder is tracked, and the tests' tokens are not."""
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    assert not [p for p in tracked if Path(p).name == "api_token" or p.startswith("data/")]
    assert not [p for p in tracked if p.endswith((".sqlite3", ".env", ".pem", ".key"))]
    ignored = subprocess.run(
        ["git", "check-ignore", "data/api_token"], cwd=ROOT, capture_output=True, text=True
    )
    assert ignored.returncode == 0, "data/ must be in .gitignore"
