"""Projects."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from backend.schemas.base import Public


class ProjectPublic(Public):
    id: int
    name: str
    description: str
    created_at: datetime


class ProjectsPublic(BaseModel):
    items: list[ProjectPublic]


class ProjectCreate(BaseModel):
    name: str = Field(min_length=1, max_length=100)
    description: str = ""
