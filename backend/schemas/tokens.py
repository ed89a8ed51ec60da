"""API tokens."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from backend.schemas.base import Input, Public


class ApiTokenCreate(Input):
    name: str = Field(min_length=1, max_length=100)
    # Not nullable: a token that never expires is refused. The maximum is a server setting,
    # so the service checks it (backend.services.users.create_api_token).
    expires_in_days: float = Field(
        None,  # type: ignore[assignment]
        gt=0,
        description="days until the token expires; omitted: the server's maximum "
        "(BACKSEAT_API_TOKEN_MAX_DAYS, 90 by default). More than the maximum is refused: every token expires",
    )


class ApiTokenPublic(Public):
    id: int
    name: str
    prefix: str
    created_at: datetime
    expires_at: datetime = Field(
        description="every token expires (at most BACKSEAT_API_TOKEN_MAX_DAYS after it was made)"
    )
    revoked_at: datetime | None
    last_used_at: datetime | None


class ApiTokenCreated(ApiTokenPublic):
    token: str = Field(description="shown once; store it now")


class ApiTokensPublic(BaseModel):
    items: list[ApiTokenPublic]
