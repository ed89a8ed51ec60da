"""Project members."""

from __future__ import annotations

from pydantic import BaseModel

from backend.models import Role
from backend.schemas.base import Id, Input


class MemberUpsert(Input):
    user_id: Id
    role: Role = Role.annotator


class MemberPublic(BaseModel):
    user_id: int
    username: str
    role: Role


class MembersPublic(BaseModel):
    items: list[MemberPublic]
