"""User accounts."""

from __future__ import annotations

from pydantic import BaseModel, Field

from backend.models import Role
from backend.schemas.base import Input, Public


class UserPublic(Public):
    id: int
    username: str
    role: Role
    is_active: bool
    imported: bool = Field(
        False,
        description="an account made for imported labels: nobody can log in as it until it gets a password",
    )
    synthetic: bool = Field(False, description="the synthetic backseat driver's account, not a person")


class UsersPublic(BaseModel):
    items: list[UserPublic]


class UserCreate(Input):
    username: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=8, max_length=256)
    role: Role = Role.annotator


class UserUpdate(Input):
    role: Role | None = None
    is_active: bool | None = None
    password: str | None = Field(None, min_length=8, max_length=256)
