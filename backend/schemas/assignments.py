"""Which annotators label which drives."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field


class AssignmentCreate(BaseModel):
    user_id: int


class AssignmentPublic(BaseModel):
    drive_id: int
    user_id: int
    username: str
    assigned_at: datetime


class AssignmentsPublic(BaseModel):
    items: list[AssignmentPublic]


class BulkAssign(BaseModel):
    drive_ids: list[int] = Field(min_length=1, max_length=10000)
    user_ids: list[int] = Field(min_length=1, max_length=1000)
    k: int = Field(1, ge=1, description="annotators per drive (overlap, for agreement)")


class BulkAssignPublic(BaseModel):
    created: list[AssignmentPublic]
    kept: int = Field(description="drives that already had k of these annotators")
