"""Which annotators label which drives."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from backend.schemas.base import Id, Input


class AssignmentCreate(Input):
    user_id: Id


class AssignmentPublic(BaseModel):
    drive_id: int
    user_id: int
    username: str
    assigned_at: datetime


class AssignmentsPublic(BaseModel):
    items: list[AssignmentPublic]


class BulkAssign(Input):
    drive_ids: list[Id] = Field(min_length=1, max_length=10000)
    user_ids: list[Id] = Field(min_length=1, max_length=1000)
    k: Id = Field(1, description="annotators per drive (overlap, for agreement)")


class BulkAssignPublic(BaseModel):
    created: list[AssignmentPublic]
    kept: int = Field(description="drives that already had k of these annotators")
