"""Logging in."""

from __future__ import annotations

from pydantic import Field

from backend.schemas.base import Input


class LoginRequest(Input):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=256)
