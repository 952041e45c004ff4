"""Bearer tokens with roles: viewer reads, operator also writes, plans and moves the robot.

A token may also carry a name (``{"role": "operator", "name": "j.doe"}``): every write the
console records stores that name, never the token. A token given as a plain role is named
after its role and its place in the settings ("operator (token 1)"), so old settings keep
working and their writes can still be told apart.
"""

from __future__ import annotations

import hmac
import os
import secrets
import sys
from dataclasses import dataclass
from pathlib import Path

from app.errors import AppError, ForbiddenError
from app.settings import Role, TokenSpec

ROLE_RANK: dict[Role, int] = {"viewer": 0, "operator": 1}
TOKEN_FILE = "api_token"


class UnauthorizedError(AppError):
    status = 401
    title = "Unauthorized"


@dataclass(frozen=True)
class Principal:
    """Who sent a request: the token's role and name (what writes are recorded under)."""

    role: Role
    name: str


def principals(tokens: dict[str, Role | TokenSpec]) -> list[tuple[str, Principal]]:
    """Each token with its principal; a plain role is named after it and its position."""
    out = []
    for index, (token, spec) in enumerate(tokens.items(), start=1):
        if isinstance(spec, TokenSpec):
            out.append((token, Principal(spec.role, spec.name)))
        else:
            out.append((token, Principal(spec, f"{spec} (token {index})")))
    return out


class TokenRegistry:
    """Checks tokens in constant time. Never logs or returns a token."""

    def __init__(self, tokens: dict[str, Role | TokenSpec]) -> None:
        if not tokens:
            raise ValueError("at least one token is needed")
        self._tokens = [(t.encode(), who) for t, who in principals(tokens)]

    def principal_of(self, token: str | None) -> Principal | None:
        if not token:
            return None
        candidate = token.encode()
        found: Principal | None = None
        for known, who in self._tokens:  # look at every token: time does not tell which matched
            if hmac.compare_digest(known, candidate):
                found = who
        return found

    def role_of(self, token: str | None) -> Role | None:
        who = self.principal_of(token)
        return None if who is None else who.role

    def require(self, token: str | None, role: Role) -> Role:
        return self.require_principal(token, role).role

    def require_principal(self, token: str | None, role: Role) -> Principal:
        """The token's principal if it has ``role``; UnauthorizedError or ForbiddenError."""
        who = self.principal_of(token)
        if who is None:
            raise UnauthorizedError(
                "a valid bearer token is required: send 'Authorization: Bearer <token>'"
                if token is None
                else "the token is not valid"
            )
        if ROLE_RANK[who.role] < ROLE_RANK[role]:
            raise ForbiddenError(f"this needs the {role} role; the token has the {who.role} role")
        return who


def load_or_create_tokens(
    configured: dict[str, Role | TokenSpec], data_dir: Path
) -> dict[str, Role | TokenSpec]:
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
