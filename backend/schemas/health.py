"""The health check."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field


class ComponentHealth(BaseModel):
    ok: bool
    detail: str


class HealthPublic(BaseModel):
    status: Literal["ok", "degraded"] = Field(description="ok when every component is ok, else degraded")
    version: str
    components: dict[str, ComponentHealth]
