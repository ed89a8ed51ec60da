"""What the job form offers (GET /api/training-options)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field


class TrainingPresetPublic(BaseModel):
    name: str
    title: str
    note: str = Field(description="what the preset does")
    duration: str = Field(description="how long it should take on the Demo project with 2 CPU cores")
    config: dict[str, object] = Field(description="the TrainJobConfig fields it sets")
    evaluate: dict[str, object] = Field(description="the EvalSpec fields it sets")
    default: bool


class TrainingLossPublic(BaseModel):
    name: str
    summary: str
    hyperparams: list[str] = Field(description="TrainJobConfig fields this loss reads")


class TrainingNetPublic(BaseModel):
    name: str
    default_lr: float
    why: str


class TrainingFieldPublic(BaseModel):
    """A TrainConfig setting as the core declares it (backseat.fields.describe)."""

    name: str
    description: str
    group: str = Field("", description="where the form shows it: 'loss', 'optimizer', 'loss: weighted', ...")
    kind: Literal["number", "integer", "boolean", "text", "list", "choice"]
    default: Any = None
    optional: bool = Field(description="empty means 'none' / the default rule in the description")
    minimum: float | None = None
    exclusive_minimum: float | None = None
    maximum: float | None = None
    choices: list[str] | None = Field(None, description="kind 'choice': the values it may take")


class TrainingOptionsPublic(BaseModel):
    """What the job form offers: presets, losses with their hyperparameters, networks, tracks,
    and every TrainJobConfig field with its help text, default and bounds."""

    presets: list[TrainingPresetPublic]
    fields: list[TrainingFieldPublic]
    losses: list[TrainingLossPublic]
    nets: list[TrainingNetPublic]
    tracks: list[str]
