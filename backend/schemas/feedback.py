"""Feedback settings and per-frame feedback."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from backend.schemas.base import Input, Public


class FeedbackParams(Input):
    """How feedback is computed from corrections: the one model the API, the feedback service
    and snapshots validate with."""

    model_config = ConfigDict(extra="forbid")

    eps_deg: float = Field(5.0, ge=0, description="tolerance in degrees")
    normalize: Literal["max", "authors"] | Annotated[float, Field(gt=0, strict=True)] = Field(
        "max", description="'max' (largest |c| in the scope), 'authors' (fixed 22°) or degrees"
    )
    scope: Literal["dataset", "drive", "annotator"] = "dataset"
    aggregate: Literal["mean", "median"] = "mean"


class FeedbackSettingCreate(Input):
    name: str = Field("default", min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.-]+$")
    params: FeedbackParams


class FeedbackSettingPublic(Public):
    id: int | None
    project_id: int
    name: str
    version: int
    params: dict[str, Any]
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
