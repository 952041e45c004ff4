"""``python -m app``: start the console with settings from the environment (``CDPR_*``).

This is the one way to start it (``make run``, the test harnesses): it raises the open-file
limit, runs uvicorn with the slow-request guards of app.http_guard, and serves https when
a certificate is configured or ``CDPR_TLS=self_signed`` (app.tls).
"""

from __future__ import annotations

import sys
from pathlib import Path

import uvicorn

from app.http_guard import HttpLimits, guarded_protocol, limits_for_file_limit, raise_file_limit
from app.main import create_app
from app.settings import Settings


def tls_files(settings: Settings) -> tuple[Path | None, Path | None]:
    """The certificate and key to serve https with, or ``(None, None)`` for plain http."""
    if settings.tls_certfile is not None:
        return settings.tls_certfile, settings.tls_keyfile
    if settings.tls == "self_signed":
        from app.tls import fingerprint_sha256, self_signed_certificate

        cert, key = self_signed_certificate(settings.data_dir, settings.host)
        print(
            f"cdpr console: self-signed certificate {cert}\n"
            f"  SHA-256 fingerprint (compare with the browser's): {fingerprint_sha256(cert)}",
            file=sys.stderr,
            flush=True,
        )
        return cert, key
    return None, None


def main() -> None:
    settings = Settings()
    file_limit = raise_file_limit()
    limits = limits_for_file_limit(
        HttpLimits(
            header_timeout_s=settings.header_timeout_s,
            body_timeout_s=settings.body_timeout_s,
            max_connections=settings.max_connections,
            max_waiting=settings.max_waiting_connections,
        ),
        file_limit,
    )
    certfile, keyfile = tls_files(settings)
    app = create_app(settings)
    scheme = "https" if certfile is not None else "http"
    shown = "localhost" if settings.host in ("127.0.0.1", "::1") else settings.host
    print(f"cdpr console: open {scheme}://{shown}:{settings.port}/", flush=True)
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        log_level=settings.log_level,
        http=guarded_protocol(limits),
        # Served directly, behind no proxy: a local process could otherwise name any client
        # address in X-Forwarded-For (trusted from loopback) and escape the sign-in throttle.
        proxy_headers=False,
        ssl_certfile=certfile,
        ssl_keyfile=keyfile,
    )


if __name__ == "__main__":
    main()
