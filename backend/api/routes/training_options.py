"""What a training job can be: presets, losses and their hyperparameters, networks, tracks.

The job form is built from this, so a preset, loss or network added to the core shows up in
the web without a second list."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api.deps import CurrentUser
from backend.schemas.jobs import TRACKS
from backend.schemas.training_options import (
    TrainingFieldPublic,
    TrainingLossPublic,
    TrainingNetPublic,
    TrainingOptionsPublic,
    TrainingPresetPublic,
)
from backseat import losses, nets, presets
from backseat.fields import describe
from backseat.train import JOB_FIELDS, TrainConfig

router = APIRouter(tags=["jobs"])


def _fields() -> list[TrainingFieldPublic]:
    """TrainConfig's settings as the core describes them (backseat.fields.describe)."""
    return [TrainingFieldPublic.model_validate(doc) for doc in describe(TrainConfig, JOB_FIELDS)]


@router.get("/training-options", response_model=TrainingOptionsPublic)
def training_options(_: CurrentUser) -> TrainingOptionsPublic:
    """The presets (the default first), the losses with the config fields each reads, and
    the networks with their default learning rates."""
    names = sorted(presets.PRESETS, key=lambda n: n != presets.DEFAULT_PRESET)
    return TrainingOptionsPublic(
        presets=[
            TrainingPresetPublic(
                name=n,
                title=p.title,
                note=p.note,
                duration=p.duration,
                config={**p.train, **p.data},
                evaluate=dict(p.evaluate),
                default=n == presets.DEFAULT_PRESET,
            )
            for n in names
            for p in [presets.PRESETS[n]]
        ],
        losses=[
            TrainingLossPublic(name=name, summary=spec.summary, hyperparams=list(spec.fields))
            for name, spec in losses.REGISTRY.items()
        ]
        + [
            TrainingLossPublic(
                name="fnet",
                summary="FNet: predict f for (frame, angle); steer by the best candidate angle",
                hyperparams=list(losses.FNET_HYPERPARAMS),
            )
        ],
        fields=_fields(),
        nets=[TrainingNetPublic(name=n, default_lr=d.lr, why=d.why) for n, d in nets.NET_DEFAULTS.items()],
        tracks=list(TRACKS),
    )
