"""Bearer tokens with roles: viewer reads, operator also writes, plans and moves the robot."""

from __future__ import annotations

import hmac
import os
import secrets
import sys
from pathlib import Path

from app.errors import AppError, ForbiddenError
from app.settings import Role

ROLE_RANK: dict[Role, int] = {"viewer": 0, "operator": 1}
TOKEN_FILE = "api_token"


class UnauthorizedError(AppError):
    status = 401
    title = "Unauthorized"


class TokenRegistry:
    """Checks tokens in constant time. Never logs or returns a token."""

    def __init__(self, tokens: dict[str, Role]) -> None:
        if not tokens:
            raise ValueError("at least one token is needed")
        self._tokens = [(t.encode(), role) for t, role in tokens.items()]

    def role_of(self, token: str | None) -> Role | None:
        if not token:
            return None
        candidate = token.encode()
        found: Role | None = None
        for known, role in self._tokens:  # look at every token: time does not tell which matched
            if hmac.compare_digest(known, candidate):
                found = role
        return found

    def require(self, token: str | None, role: Role) -> Role:
        have = self.role_of(token)
        if have is None:
            raise UnauthorizedError(
                "a valid bearer token is required: send 'Authorization: Bearer <token>'"
                if token is None
                else "the token is not valid"
            )
        if ROLE_RANK[have] < ROLE_RANK[role]:
            raise ForbiddenError(f"this needs the {role} role; the token has the {have} role")
        return have


def load_or_create_tokens(configured: dict[str, Role], data_dir: Path) -> dict[str, Role]:
    """The configured tokens, or one operator token kept in data_dir/api_token (mode 0600).

    A new token is printed once, to the terminal of whoever started the service.
    """
    if configured:
        return dict(configured)
    data_dir.mkdir(parents=True, exist_ok=True)
    path = data_dir / TOKEN_FILE
    if path.exists():
        os.chmod(path, 0o600)
        token = path.read_text().strip()
        if token:
            print(f"cdpr console: operator token in {path}", file=sys.stderr, flush=True)
            return {token: "operator"}
    token = secrets.token_urlsafe(24)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as handle:
        handle.write(token + "\n")
    print(
        f"cdpr console: created operator token (kept in {path}):\n  {token}",
        file=sys.stderr,
        flush=True,
    )
    return {token: "operator"}
