"""Dataset snapshots."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field

from backend.schemas.base import Public


class SplitParams(BaseModel):
    val_frac: float = Field(0.15, ge=0, lt=1)
    how: Literal["blocks", "random"] = "blocks"
    seed: int = 0


class LabelSelection(BaseModel):
    """Which labels a snapshot takes: some annotators only, and/or only reviewed passes."""

    annotator_ids: list[int] | None = Field(None, description="default: every annotator")
    review: Literal["all", "approved", "not_rejected"] = Field(
        "all", description="all passes, only approved ones, or all but rejected ones"
    )
    include_synthetic: bool = Field(
        False,
        description="also the synthetic backseat driver's labels (left out by default, so that "
        "a snapshot never mixes them with people's unasked); a synthetic account named in "
        "annotator_ids is taken either way",
    )


class DatasetCreate(BaseModel):
    name: str = Field(min_length=1, max_length=100)
    drive_ids: list[int] | None = Field(None, description="default: every labeled drive of the project")
    rounds: list[int] | None = Field(
        None,
        description="only drives of these rounds (0: demonstrations and imports; k: rollouts); default: all",
    )
    feedback_setting: str = "default"
    feedback_version: int | None = Field(None, description="default: the latest version")
    fps: float | None = Field(2.0, description="training sampling rate; null keeps every labeled frame")
    split: SplitParams = Field(default_factory=SplitParams)
    labels: LabelSelection = Field(
        default_factory=lambda: LabelSelection(), description="whose passes the labels come from"
    )


class DatasetPublic(Public):
    id: int
    project_id: int
    name: str
    params: dict[str, Any]
    normalizer_deg: float | None
    n_frames: int
    storage_prefix: str
    status: str
    created_at: datetime
    created_by: int | None


class DatasetsPublic(BaseModel):
    items: list[DatasetPublic]
