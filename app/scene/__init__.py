"""The operator's 3D scene (viser): the only package that imports viser.

``Scene(services)`` owns the viser server and every handle; the rest of the console asks
it to start, stop, and for its port and client page (``app.api.pages`` serves that page and
proxies its WebSocket, so the operator opens only the console's port).
"""

from app.scene.console import Scene, client_html_path

__all__ = ["Scene", "client_html_path"]
