"""GET /scene/state's wire model (app/api/wire/scene.py) lists every key of the scene's
state, and sending the state through it changes nothing a client reads."""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel

from app.api.wire.scene import SceneState
from tests.app.scene.conftest import FakeClient
from tests.app.scene.test_scene import click


def _unlisted(model: BaseModel, path: str = "") -> list[str]:
    found = [f"{path}{key}" for key in model.model_extra or {}]
    for name in type(model).model_fields:
        value = getattr(model, name)
        for i, item in enumerate(value if isinstance(value, list) else [value]):
            if isinstance(item, BaseModel):
                found += _unlisted(item, f"{path}{name}[{i}].")
    return found


def _as_served(state: dict[str, Any]) -> str:
    """What the route sends: the state through its response model (FastAPI's way)."""
    model = SceneState.model_validate(state)
    return json.dumps(model.model_dump(mode="json", exclude_unset=True), sort_keys=True)


def test_the_state_with_a_draft_and_a_preview_is_listed_whole_and_sent_as_is(
    scene: Any, client: FakeClient
) -> None:
    empty = scene.state()
    assert _unlisted(SceneState.model_validate(empty)) == []
    assert _as_served(empty) == json.dumps(json.loads(json.dumps(empty)), sort_keys=True)
    click(scene, client, 1000.0, 800.0)
    click(scene, client, 1500.0, 1000.0)
    scene.plan(client)
    planned = scene.state()
    assert planned["preview"] is not None and len(planned["draft"]["waypoints"]) == 2
    assert _unlisted(SceneState.model_validate(planned)) == []
    assert _as_served(planned) == json.dumps(json.loads(json.dumps(planned)), sort_keys=True)
