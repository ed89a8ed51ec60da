"""Trained models."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from backend.schemas.base import Public
from backend.schemas.evaluations import EvaluationPublic


class ModelPublic(Public):
    id: int
    project_id: int
    name: str
    job_id: int | None
    snapshot_id: int | None
    grid_id: int | None
    config: dict[str, object]
    metrics: dict[str, object]
    artifact_key: str
    code_version: str
    created_at: datetime
    evaluations: list[EvaluationPublic] = Field(default_factory=list)


class ModelsPublic(BaseModel):
    items: list[ModelPublic]
