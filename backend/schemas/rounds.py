"""Rounds of on-policy labeling (backend/services/round_chain.py)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field, field_validator

from backend.schemas.base import Id, Index, Input
from backend.schemas.datasets import LabelSelection
from backend.schemas.jobs import EvalSpec
from backseat.presets import DEFAULT_PRESET, PRESETS


class RoundCreate(Input):
    """Start the project's next round."""

    preset: str = Field(DEFAULT_PRESET, description=f"training preset: one of {', '.join(PRESETS)}")
    rounds: list[Index] | None = Field(
        None, description="the earlier rounds the model trains on (0: demonstrations); default: all"
    )
    labels: LabelSelection = Field(
        default_factory=lambda: LabelSelection(), description="whose passes the snapshot takes"
    )
    fps: float | None = Field(2.0, ge=0.1, le=60, description="the snapshot's training sampling rate")
    labeler: Literal["synthetic", "annotators"] = Field(
        "synthetic", description="who labels the rollouts: the synthetic backseat driver, or people"
    )
    annotator_ids: list[Id] = Field(
        default_factory=list, description="labeler 'annotators': the rollouts are shared among them"
    )
    trials: int = Field(4, ge=1, le=32, description="rollouts: drives of the new model, each to its failure")
    max_minutes: float = Field(2.0, gt=0, le=60, description="rollouts: drive time of all of them, at most")
    compare_bc: bool = Field(True, description="also train behavioral cloning on the same snapshot")
    evaluate: EvalSpec | None = Field(
        None, description="where both models are evaluated (fields left out: the preset's evaluation)"
    )

    @field_validator("preset")
    @classmethod
    def _known_preset(cls, v: str) -> str:
        if v not in PRESETS:
            raise ValueError(f"unknown preset {v!r}; one of {', '.join(PRESETS)}")
        return v


class RoundModel(BaseModel):
    job_id: int
    status: str = Field(description="the training job's status")
    model_id: int | None
    evaluation_id: int | None
    time_lasted_s: dict[str, float] | None = Field(
        description="mean, std, min, max over its evaluation's trials; null until evaluated"
    )


class RoundPublic(BaseModel):
    id: int
    project_id: int
    number: int
    status: str
    step: str = Field(description="what it waits for: train, rollouts, labeling; done")
    message: str
    spec: dict[str, Any]
    snapshot_id: int | None
    labeled_minutes: float | None = Field(description="minutes of labeled driving it trained on")
    model: RoundModel | None = Field(description="the model trained with the round's preset")
    bc: RoundModel | None = Field(description="behavioral cloning on the same snapshot")
    drive_ids: list[int] = Field(
        description="its drives: rollouts saved as drives of round `number`, and drives the car "
        "recorded with its model (imported with model_id / round)"
    )
    interventions: int = Field(
        0, description="takeovers by a person over its drives the car's pilot drove (0: none recorded)"
    )
    engaged_share: float | None = Field(
        None, description="share of those drives' frames the pilot drove; null when none says"
    )
    created_at: datetime
    finished_at: datetime | None


class RoundsPublic(BaseModel):
    items: list[RoundPublic]
