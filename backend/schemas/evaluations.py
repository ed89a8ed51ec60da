"""Evaluations of a trained model and their trials."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from backend.schemas.base import Public
from backend.schemas.jobs import EvalSpec, PresetName


class EvaluationCreate(EvalSpec):
    preset: PresetName | None = None  # type: ignore[valid-type]


class EvalTrialPublic(Public):
    trial: int
    seed: int
    time_lasted_s: float
    distance_m: float
    mean_abs_lateral_m: float
    interventions_per_km: float
    reason: str
    result: dict[str, object]
    video_url: str | None = None


class EvaluationPublic(Public):
    id: int
    project_id: int
    model_id: int
    job_id: int | None
    status: str = "queued"
    progress: float = Field(1.0, description="share of the evaluation driven, 0-1 (its job's)")
    eta_s: float | None = Field(None, description="seconds left while it runs (its job's estimate)")
    trials_done: int = Field(0, description="trials finished so far")
    message: str = ""
    simulator: str
    track: str
    trials: int
    seed: int
    max_seconds: float | None
    summary: dict[str, object]
    created_at: datetime
    finished_at: datetime | None
    trial_rows: list[EvalTrialPublic] = Field(default_factory=list)


class EvaluationsPublic(BaseModel):
    items: list[EvaluationPublic]
