"""What a training job can be: presets, losses and their hyperparameters, networks, tracks.

The job form is built from this, so a preset, loss or network added to the core shows up in
the web without a second list."""

from __future__ import annotations

import dataclasses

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
from backseat.train import JOB_FIELDS, TrainConfig

router = APIRouter(tags=["jobs"])


def _kind(annotation: str) -> str:
    for word, kind in (("bool", "boolean"), ("list", "list"), ("int", "integer"), ("float", "number")):
        if word in annotation:
            return kind
    return "text"


def _fields() -> list[TrainingFieldPublic]:
    out = []
    for f in dataclasses.fields(TrainConfig):
        if f.name not in JOB_FIELDS:
            continue
        ann = str(f.type)
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        out.append(
            TrainingFieldPublic(
                name=f.name,
                description=f.metadata["doc"],
                kind=_kind(ann),
                default=default,
                optional="None" in ann,
                minimum=f.metadata.get("ge"),
                exclusive_minimum=f.metadata.get("gt"),
                maximum=f.metadata.get("le"),
            )
        )
    return out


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
            TrainingLossPublic(name=name, summary=spec.summary, hyperparams=list(spec.hyperparams.values()))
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
