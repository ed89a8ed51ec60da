"""Rounds of on-policy labeling (backend/services/round_chain.py)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field, field_validator

from backend.schemas.base import Id, Index, Input
from backend.schemas.datasets import LabelSelection
from backend.schemas.jobs import EvalSpec
from backend.services.rounds import MAX_DRIVE_ALONG_MINUTES
from backseat.presets import DEFAULT_PRESET, PRESETS
from backseat.sim.intervener import INTERVENER_PRESETS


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
    labeler: Literal["synthetic", "annotators", "live"] = Field(
        "synthetic",
        description="who labels the round: the synthetic backseat driver or people label its rollouts "
        "afterwards; live: the chosen annotators (or the synthetic intervener) drive along with the "
        "model and take over, each in a drive-along task of their queue",
    )
    annotator_ids: list[Id] = Field(
        default_factory=list,
        description="labeler 'annotators': the rollouts are shared among them; 'live': each gets a "
        "drive-along task",
    )
    intervener: str | None = Field(
        None,
        description="labeler 'live' without people: the synthetic intervener's preset that drives "
        f"along (the worker drives its task); one of {', '.join(INTERVENER_PRESETS)}",
        json_schema_extra={"enum": [*INTERVENER_PRESETS, None]},
    )
    drive_along_minutes: float = Field(
        2.0,
        gt=0,
        le=MAX_DRIVE_ALONG_MINUTES,
        description="labeler 'live': minutes each drive-along task drives with the model",
    )
    trials: int = Field(4, ge=1, le=32, description="rollouts: drives of the new model, each to its failure")
    max_minutes: float = Field(2.0, gt=0, le=60, description="rollouts: drive time of all of them, at most")
    compare_bc: bool = Field(True, description="also train behavioral cloning on the same snapshot")
    evaluate: EvalSpec | None = Field(
        None, description="where both models are evaluated (fields left out: the preset's evaluation)"
    )

    @field_validator("intervener")
    @classmethod
    def _known_intervener(cls, v: str | None) -> str | None:
        if v is not None and v not in INTERVENER_PRESETS:
            raise ValueError(f"unknown intervener preset {v!r}; one of {', '.join(INTERVENER_PRESETS)}")
        return v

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


class DriveAlongTaskPublic(BaseModel):
    """A live round's task: drive along with its model (backend/services/drive_along_tasks.py)."""

    id: int
    project_id: int
    project: str
    round_id: int
    round: int | None
    round_status: str = Field(description="the round's status: an open task of an ended round is moot")
    user_id: int | None = Field(description="who drives it; null: the synthetic intervener")
    username: str | None
    intervener: str | None = Field(
        description="the synthetic intervener's preset driving it, if not a person"
    )
    model_id: int | None
    model_name: str | None
    track: str
    seed: int = Field(description="the track's seed (training split)")
    minutes: float = Field(description="minutes of drive-along it asks for")
    driven_s: float = Field(description="seconds driven so far, over its saved drive-alongs")
    remaining_s: float = Field(description="seconds still to drive; 0 once complete")
    drive_ids: list[int] = Field(description="its saved drive-alongs")
    completed_at: datetime | None
    created_at: datetime
    url: str = Field(description="the Drive page preset for it: /drive?project=&model=&track=&seed=&task=")


class DriveAlongTasksPublic(BaseModel):
    items: list[DriveAlongTaskPublic]


class RoundPublic(BaseModel):
    id: int
    project_id: int
    number: int
    status: str
    step: str = Field(
        description="what it waits for: train, rollouts, labeling (offline rounds), drive-along "
        "(live rounds: its tasks' minutes); done"
    )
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
    tasks: list[DriveAlongTaskPublic] = Field(
        default_factory=list, description="live rounds: the drive-along tasks it waits for"
    )
    created_at: datetime
    finished_at: datetime | None


class RoundsPublic(BaseModel):
    items: list[RoundPublic]
