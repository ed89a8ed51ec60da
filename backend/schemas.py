"""Request and response bodies, named by role (Create / Update / Public)."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from backend.models import Role


class Public(BaseModel):
    model_config = ConfigDict(from_attributes=True)


class FieldError(BaseModel):
    field: str = Field(description="where the problem is, e.g. body.epochs or a file/row/field")
    message: str


class ErrorDetail(BaseModel):
    code: str = Field(description="machine-readable, e.g. not_found, validation_error, csrf_failed")
    message: str
    details: list[FieldError] = []


class ErrorResponse(BaseModel):
    """The body of every error response."""

    error: ErrorDetail


class LoginRequest(BaseModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=256)


class UserPublic(Public):
    id: int
    username: str
    role: Role
    is_active: bool


class UsersPublic(BaseModel):
    items: list[UserPublic]


class UserCreate(BaseModel):
    username: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=8, max_length=256)
    role: Role = Role.annotator


class UserUpdate(BaseModel):
    role: Role | None = None
    is_active: bool | None = None
    password: str | None = Field(None, min_length=8, max_length=256)


class ApiTokenCreate(BaseModel):
    name: str = Field(min_length=1, max_length=100)
    expires_in_days: float | None = Field(90, gt=0, le=3650, description="null: never expires")


class ApiTokenPublic(Public):
    id: int
    name: str
    prefix: str
    created_at: datetime
    expires_at: datetime | None
    revoked_at: datetime | None
    last_used_at: datetime | None


class ApiTokenCreated(ApiTokenPublic):
    token: str = Field(description="shown once; store it now")


class ApiTokensPublic(BaseModel):
    items: list[ApiTokenPublic]


class ProjectPublic(Public):
    id: int
    name: str
    description: str
    created_at: datetime


class ProjectsPublic(BaseModel):
    items: list[ProjectPublic]


class ComponentHealth(BaseModel):
    ok: bool
    detail: str


class HealthPublic(BaseModel):
    status: Literal["ok", "degraded"] = Field(description="ok when every component is ok, else degraded")
    version: str
    components: dict[str, ComponentHealth]
