"""Grids: many training jobs from one request."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from backend.schemas.base import Input, Int64, Public
from backend.schemas.jobs import EvalSpec, JobPublic, PresetName, TrainJobConfig, TrainLoss


class GridAxes(Input):
    model_config = ConfigDict(extra="forbid")

    loss: list[TrainLoss] = Field(default_factory=list, max_length=10)  # type: ignore[valid-type]
    alpha: list[float] = Field(default_factory=list, max_length=20)
    lr: list[float] = Field(default_factory=list, max_length=20)
    threshold: list[bool] = Field(default_factory=list, max_length=2)
    seed: list[Int64] = Field(default_factory=list, max_length=20)


class GridCreate(Input):
    """One request, many jobs: every combination of the axes over ``base``, each evaluated on
    ``evaluate`` when it succeeds. The paper's comparison is ``loss: [scalar], alpha: [0, 1],
    lr: [1e-6, 1e-5], seed: [0, 1, 2]`` with 8 trials each."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field("", max_length=200)
    preset: PresetName | None = None  # type: ignore[valid-type]
    base: TrainJobConfig
    axes: GridAxes
    evaluate: list[EvalSpec] = Field(min_length=1, max_length=10)
    max_jobs: int = Field(200, ge=1, le=1000, description="refuse grids larger than this")


class GridGroup(BaseModel):
    """The results of one cell of the grid (one combination of the varying axes except seed)."""

    params: dict[str, object]
    jobs: list[int]
    models: list[int]
    status: dict[str, int]
    results: dict[str, dict[str, object]]
    """Per track: time lasted over models (mean, std, min, max of each model's mean) and trials."""


class GridPublic(Public):
    id: int
    project_id: int
    name: str
    spec: dict[str, object]
    created_at: datetime
    jobs: list[JobPublic] = Field(default_factory=list)
    groups: list[GridGroup] = Field(default_factory=list)


class GridsPublic(BaseModel):
    items: list[GridPublic]
