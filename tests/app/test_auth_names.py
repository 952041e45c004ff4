"""Tokens with names: a plain role still works and is named after its place; a named
token's writes carry its name; a bad name is refused naming the token's entry."""

from __future__ import annotations

import json

import pytest
from pydantic import ValidationError

from app.auth import Principal, TokenRegistry
from app.settings import Settings, TokenSpec


def test_plain_roles_and_named_tokens_both_give_a_principal() -> None:
    registry = TokenRegistry(
        {"a": "viewer", "b": TokenSpec(role="operator", name="j.doe"), "c": "operator"}
    )
    assert registry.principal_of("a") == Principal("viewer", "viewer (token 1)")
    assert registry.principal_of("b") == Principal("operator", "j.doe")
    assert registry.principal_of("c") == Principal("operator", "operator (token 3)")
    assert registry.principal_of("d") is None and registry.role_of("b") == "operator"
    assert registry.require("b", "operator") == "operator"


def test_the_environment_takes_both_forms(monkeypatch: pytest.MonkeyPatch) -> None:
    tokens = {"s3cret": {"role": "operator", "name": "j.doe"}, "old": "viewer"}
    monkeypatch.setenv("CDPR_API_TOKENS", json.dumps(tokens))
    settings = Settings()
    assert settings.api_tokens == {"s3cret": TokenSpec(role="operator", name="j.doe"),
                                   "old": "viewer"}  # fmt: skip


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ({"role": "operator", "name": "j.doe\x1b[2J"}, "control characters"),
        ({"role": "operator", "name": "  "}, "blank"),
        ({"role": "admin", "name": "x"}, "'viewer' or 'operator'"),
        ({"role": "operator", "name": "x" * 65}, "at most 64"),
    ],
)
def test_a_bad_token_entry_is_refused_in_words(spec: dict[str, str], words: str) -> None:
    with pytest.raises(ValidationError, match=words):
        Settings(api_tokens={"t": spec})
