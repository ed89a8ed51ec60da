"""The caller's free-form app settings (``User.settings``), for what no typed setting
covers, e.g. the labeling app's gamepad calibration and chosen device. A PUT merges its
top-level keys into what is stored; ``input`` belongs to ``/me/input-settings`` (typed and
validated there) and cannot be written here."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter
from pydantic import Field

from backend.api.deps import CurrentUser, SessionDep
from backend.errors import ApiError
from backend.schemas.base import Input

router = APIRouter(prefix="/me", tags=["me"])

MAX_BYTES = 16_384
RESERVED = {"input", "imported"}


class MeSettings(Input):
    settings: dict[str, Any] = Field(
        default_factory=dict, description="top-level keys merge into the stored settings; null removes a key"
    )


@router.get("/settings", response_model=MeSettings)
def get_settings(user: CurrentUser) -> MeSettings:
    """All of the caller's stored settings."""
    return MeSettings(settings=dict(user.settings or {}))


@router.put("/settings", response_model=MeSettings)
def put_settings(body: MeSettings, db: SessionDep, user: CurrentUser) -> MeSettings:
    """Merge ``settings`` into the caller's stored settings and return the result."""
    taken = sorted(RESERVED & body.settings.keys())
    if taken:
        raise ApiError(
            422,
            "validation_error",
            f"body.settings.{taken[0]}: reserved key; use PUT /api/me/input-settings for the input settings",
            details=[{"field": f"body.settings.{k}", "message": "reserved key"} for k in taken],
        )
    merged = {**(user.settings or {}), **body.settings}
    merged = {k: v for k, v in merged.items() if v is not None}
    size = len(json.dumps(merged))
    if size > MAX_BYTES:
        raise ApiError(
            413, "too_large", f"body.settings: the stored settings would be {size} bytes, at most {MAX_BYTES}"
        )
    user.settings = merged  # a new dict, so the JSON column sees the change
    db.add(user)
    db.commit()
    return MeSettings(settings=merged)
