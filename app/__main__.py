"""``python -m app``: start the console with settings from the environment (``CDPR_*``)."""

from __future__ import annotations

import uvicorn

from app.main import create_app
from app.settings import Settings


def main() -> None:
    settings = Settings()
    app = create_app(settings)
    shown = "localhost" if settings.host in ("127.0.0.1", "::1") else settings.host
    print(f"cdpr console: open http://{shown}:{settings.port}/", flush=True)
    uvicorn.run(app, host=settings.host, port=settings.port, log_level="info")


if __name__ == "__main__":
    main()
