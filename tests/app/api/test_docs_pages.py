"""The API docs pages name no other host: their scripts and styles come from the console."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient

from app.api.docs import ASSETS


def test_the_docs_page_loads_only_from_the_console(client: TestClient) -> None:
    page = client.get("/docs")
    assert page.status_code == 200
    links = re.findall(r"(?:src|href)='([^']*)'", page.text)
    assert links and all(link.startswith("/") and not link.startswith("//") for link in links)
    assert "http" not in page.text and "<script>" not in page.text  # no inline script
    for link in links:
        assert client.get(link).status_code == 200, link
    policy = page.headers["content-security-policy"]
    assert "script-src 'self';" in policy and "http" not in policy


def test_there_is_no_redoc_page(client: TestClient) -> None:
    assert client.get("/redoc").status_code == 404  # its build loads a logo from a CDN


def test_every_docs_asset_is_served_and_an_unknown_one_is_a_404(client: TestClient) -> None:
    for name, media in ASSETS.items():
        served = client.get(f"/docs/assets/{name}")
        assert served.content and served.headers["content-type"] == media
        assert served.headers["cache-control"] == "public, max-age=86400"
        again = client.get(
            f"/docs/assets/{name}", headers={"If-None-Match": served.headers["etag"]}
        )
        assert again.status_code == 304  # the browser's copy is still the pinned package's
    missing = client.get("/docs/assets/nope.js")
    assert missing.status_code == 404
    assert "no docs asset 'nope.js'" in missing.json()["detail"]
    assert client.get("/docs/assets/..%2F__init__.py").status_code == 404
