"""/docs renders in a browser that can reach nothing but the console, as on a plant
network without internet (it was blank there: FastAPI loads Swagger UI from a CDN)."""

from __future__ import annotations

from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from tests.e2e.harness import Console, launch_client

WATCH_CSP = """
window.__csp = [];
document.addEventListener("securitypolicyviolation",
  (e) => window.__csp.push(e.violatedDirective + " " + e.blockedURI));
"""


def open_offline(playwright: Any, profile: Path, console: Console) -> tuple[Any, list[str]]:
    """A page whose every request to another host is refused and recorded."""
    context = launch_client(playwright, profile)
    own = urlsplit(console.base_url).netloc
    foreign: list[str] = []

    def route(request_route: Any) -> None:
        url = request_route.request.url
        if urlsplit(url).netloc == own or url.startswith(("data:", "blob:")):
            request_route.continue_()
        else:
            foreign.append(url)
            request_route.abort()

    context.route("**/*", route)
    page = context.pages[0] if context.pages else context.new_page()
    page.add_init_script(WATCH_CSP)
    return page, foreign


def test_the_api_docs_render_with_no_other_host(
    console: Console, playwright: Any, tmp_path: Path
) -> None:
    page, foreign = open_offline(playwright, tmp_path / "profile", console)
    try:
        page.goto(console.base_url + "/docs")
        operations = page.locator(".opblock")  # Swagger UI draws one block per operation
        operations.first.wait_for()
        assert operations.count() >= 20, "the operations were not drawn"
        page.locator("text=Emergency stop >> visible=true").first.wait_for()
        assert foreign == [], f"/docs asked another host for {foreign}"
        assert page.evaluate("window.__csp") == []
    finally:
        page.context.close()
