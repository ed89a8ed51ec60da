"""Feedback settings and per-frame feedback."""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict, Field, create_model

from backend.schemas.base import Input, Public
from backend.schemas.fields import model_fields
from backseat import feedback as _core


class _ForbidExtra(Input):
    model_config = ConfigDict(extra="forbid")


if TYPE_CHECKING:  # built at run time from backseat.feedback.FeedbackParams
    _CORE: Any = None  # each default is the core's

    class FeedbackParams(Input):
        eps_deg: float = _CORE
        normalize: str | float = _CORE
        scope: str = _CORE
        aggregate: str = _CORE

    FeedbackParamsPublic = FeedbackParams

else:
    FeedbackParams = create_model(
        "FeedbackParams",
        __base__=_ForbidExtra,
        __doc__="How feedback is computed from corrections (backseat.feedback.FeedbackParams): the one "
        "model the API, the feedback service and snapshots validate with.",
        **model_fields(_core.FeedbackParams),
    )
    FeedbackParamsPublic = create_model(
        "FeedbackParamsPublic",
        __base__=Public,
        __doc__="A feedback setting's parameters, as stored (see FeedbackParams).",
        **model_fields(_core.FeedbackParams, stored=True),
    )


class FeedbackSettingCreate(Input):
    name: str = Field("default", min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.-]+$")
    params: FeedbackParams


class FeedbackSettingPublic(Public):
    id: int | None
    project_id: int
    name: str
    version: int
    params: FeedbackParamsPublic
    created_at: datetime | None


class FeedbackSettingsPublic(BaseModel):
    items: list[FeedbackSettingPublic]


class FrameFeedback(BaseModel):
    frame: int
    theta: float
    c_deg: float = Field(description="aggregated over annotators")
    f: float


class DriveFeedbackPublic(BaseModel):
    drive_id: int
    setting: str
    setting_version: int
    params: dict[str, Any]
    normalizer_deg: float | None = Field(description="the normalizer in degrees actually used")
    label_version: int
    items: list[FrameFeedback]
