"""Location headers built from the routes themselves, never from a written-out prefix.

A created resource's address is where the router serves it: ``location_of(request,
"get_run", run_id=...)`` asks the application for the path of its ``get_run`` route, so a
router mounted under another prefix (or a renamed path) still answers with the right one.
"""

from __future__ import annotations

from fastapi import Request


def location_of(request: Request, route_name: str, **path_params: str) -> str:
    """The path of the route named ``route_name`` with ``path_params`` filled in."""
    return str(request.app.url_path_for(route_name, **path_params))
