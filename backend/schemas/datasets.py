"""Dataset snapshots."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field

from backend.schemas.base import Id, Index, Input, Int64, Public


class SplitParams(Input):
    val_frac: float = Field(0.15, ge=0, lt=1)
    how: Literal["blocks", "random"] = "blocks"
    seed: Int64 = 0


class LabelSelection(Input):
    """Which labels a snapshot takes: some annotators only, and/or only reviewed passes."""

    annotator_ids: list[Id] | None = Field(None, description="default: every annotator")
    review: Literal["all", "approved", "not_rejected"] = Field(
        "all", description="all passes, only approved ones, or all but rejected ones"
    )
    include_synthetic: bool = Field(
        False,
        description="also the synthetic backseat driver's labels (left out by default, so that "
        "a snapshot never mixes them with people's unasked); a synthetic account named in "
        "annotator_ids is taken either way",
    )


class DatasetCreate(Input):
    name: str = Field(min_length=1, max_length=100)
    drive_ids: list[Id] | None = Field(None, description="default: every labeled drive of the project")
    rounds: list[Index] | None = Field(
        None,
        description="only drives of these rounds (0: demonstrations and imports; k: rollouts); default: all",
    )
    feedback_setting: str = "default"
    feedback_version: Index | None = Field(None, description="default: the latest version")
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
