"""Signing in from another machine: https with a first-run certificate, or words saying why
plain http cannot keep the (Secure) cookie there, instead of a sign-in loop."""

from __future__ import annotations

import stat
from pathlib import Path

import httpx
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from app.tls import fingerprint_sha256, self_signed_certificate

from .slow_clients import OPERATOR_TOKEN, console_process


def test_self_signed_tls_serves_https_with_the_certificate_it_made(tmp_path: Path) -> None:
    with console_process(tmp_path, tls="self_signed") as served:
        assert served.base_url.startswith("https://")
        cert, key = tmp_path / "data" / "tls" / "cert.pem", tmp_path / "data" / "tls" / "key.pem"
        assert stat.S_IMODE(key.stat().st_mode) == 0o600
        with httpx.Client(base_url=served.base_url, verify=served.verify, timeout=10) as http:
            login = http.post("/login", json={"token": OPERATOR_TOKEN})
            assert login.status_code == 200, login.text
            assert http.get("/api/v1/robot").status_code == 200  # GET: the cookie, no Origin
        with httpx.Client(base_url=f"http://127.0.0.1:{served.port}", timeout=10) as plain:
            try:
                refused = plain.get("/api/v1/health").status_code
            except httpx.TransportError:
                refused = 0
            assert refused != 200  # no plain http beside it
        assert f"open https://localhost:{served.port}/" in served.log()
        assert fingerprint_sha256(cert) in served.log()


def test_the_certificate_is_made_once_and_kept(tmp_path: Path) -> None:
    cert, key = self_signed_certificate(tmp_path, "0.0.0.0")
    first = cert.read_bytes(), key.read_bytes()
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    cert, key = self_signed_certificate(tmp_path, "0.0.0.0")
    assert (cert.read_bytes(), key.read_bytes()) == first


def test_sign_in_over_plain_http_off_loopback_says_why_it_cannot(settings: Settings) -> None:
    app = create_app(settings)
    with TestClient(app, base_url="http://console.plant.example:8000") as client:
        refused = client.post("/login", json={"token": "op-token"})
    assert refused.status_code == 403
    assert refused.headers["content-type"] == "application/problem+json"
    assert "set-cookie" not in refused.headers  # no cookie the browser would drop anyway
    detail = refused.json()["detail"]
    assert "plain http at 'console.plant.example'" in detail
    assert "only over https" in detail and "CDPR_TLS=self_signed" in detail
    with TestClient(app, base_url="https://console.plant.example") as client:
        assert client.post("/login", json={"token": "op-token"}).status_code == 200
