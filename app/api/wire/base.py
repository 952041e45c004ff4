"""The base of every wire model that describes an answer built as a dict by a service."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class WireOut(BaseModel):
    """An answer's named shape. Keys the model does not list pass through unchanged (a
    service that adds one breaks no client); the tests hold the listed keys complete."""

    model_config = ConfigDict(extra="allow")
