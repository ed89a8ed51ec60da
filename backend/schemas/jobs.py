"""Training jobs: the job config (read from backseat.train.TrainConfig), where to evaluate
the model it makes, and the job rows."""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Annotated, Any, Literal

from annotated_types import Ge, Le
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, create_model, field_validator

from backend.schemas.base import INT64_MAX, INT64_MIN, Id, Index, Input, Public
from backseat import losses as _losses
from backseat import nets as _nets
from backseat import presets as _presets
from backseat.sim import tracks as _tracks

Simulator = Literal["auto", "lanefollow", "carracing", "offline", "replay"]
RECORDED_SIMULATORS = ("offline", "replay")
"""Evaluations on a snapshot's recorded drives instead of a simulator (backseat.recorded_eval)."""
TRACKS = _tracks.track_names()
"""Tracks of the built-in simulator (backseat.sim.env.make_track)."""
if TYPE_CHECKING:  # built at run time from the track registry; to mypy a str
    TrackName = str
else:
    TrackName = Literal[tuple([*TRACKS, "carracing"])]


class EvalSpec(Input):
    """Where and how long to evaluate a model."""

    model_config = ConfigDict(extra="forbid")

    simulator: Simulator = Field(
        "auto",
        description=(
            "auto: what fits the training data (the built-in simulator for drives recorded in it; "
            "offline and replay for any other drives; all three for a mix); lanefollow: the "
            "built-in LaneFollow-v0; carracing: CarRacing-v3 (Box2D); offline: the model's "
            "steering against the labels of a snapshot's recorded drives; replay: DAVE-2's "
            "closed loop on those drives (needs drives whose camera is known)"
        ),
    )
    track: TrackName = Field(
        "paper-like",
        validate_default=True,
        description=f"built-in simulator: one of {', '.join(TRACKS)}; CarRacing: 'carracing'",
    )
    track_seed: Index | None = Field(
        None, description="a fixed track; null: a new eval-split track per trial"
    )
    trials: int = Field(8, ge=1, le=100, description="independent trials (the paper: 8)")
    seed: Index = Field(0, description="spawns the per-trial seeds")
    max_seconds: float | None = Field(None, gt=0, le=3600, description="cap on each trial (s)")
    snapshot_id: Id | None = Field(
        None,
        description="offline / replay: the snapshot whose recorded drives to use; empty: the model's own",
    )
    split: Literal["validation", "all"] = Field(
        "validation",
        description=(
            "offline / replay: the frames the model held out when it trained on the snapshot "
            "(validation), or every labeled frame (all: for a snapshot of held-out drives)"
        ),
    )
    video: bool = Field(True, description="record VP8 .webm videos (of the first video_trials trials)")
    video_trials: int = Field(
        1,
        ge=0,
        le=100,
        description=(
            "how many trials get a video, from the first: encoding is most of an evaluation's "
            "time (8 videos made it 3-6x slower on 2 cores)"
        ),
    )

    @field_validator("track")
    @classmethod
    def _check_track(cls, track: str, info: ValidationInfo) -> str:
        simulator = info.data.get("simulator", "lanefollow")
        if simulator == "carracing":
            return "carracing"
        if track not in TRACKS:
            raise ValueError(f"{track!r} is not one of {list(TRACKS)}")
        return track


def _train_job_fields() -> dict[str, Any]:
    """TrainJobConfig's fields, read from backseat.train.TrainConfig: its defaults, help texts
    and bounds. The loss and network fields accept the names the core's registries hold."""
    import dataclasses
    import typing

    from backseat.train import JOB_FIELDS, TrainConfig

    hints = typing.get_type_hints(TrainConfig)
    types: dict[str, Any] = {"loss": TrainLoss, "net": NetName}
    out: dict[str, Any] = {}
    for f in dataclasses.fields(TrainConfig):
        if f.name not in JOB_FIELDS:
            continue
        meta = dict(f.metadata)
        kw: dict[str, Any] = {k: meta[k] for k in ("ge", "gt", "le") if k in meta}
        kw["description"] = meta["doc"]
        if f.name == "device":
            kw["pattern"] = r"^(auto|cpu|mps|cuda(:\d+)?)$"
        typ = types.get(f.name, hints[f.name])
        if typ in (int, int | None):  # bounded to int64 in the OpenAPI, as in the database
            gt = kw.pop("gt", None)
            lo = kw.pop("ge", INT64_MIN if gt is None else int(gt) + 1)
            bounded = Annotated[int, Ge(int(lo)), Le(int(kw.pop("le", INT64_MAX)))]
            typ = bounded if typ is int else bounded | None
        if f.default_factory is not dataclasses.MISSING:
            kw["default_factory"] = f.default_factory
        else:
            kw["default"] = f.default
        out[f.name] = (typ, Field(**kw))
    return out


TrainLoss = Literal[tuple([*_losses.REGISTRY, "fnet"])]  # type: ignore[valid-type]
NetName = Literal[tuple(_nets.NET_DEFAULTS)]  # type: ignore[valid-type]
PresetName = Literal[tuple(_presets.PRESETS)]  # type: ignore[valid-type]


if TYPE_CHECKING:  # built at run time from TrainConfig; mypy sees its job-level fields and Any

    class TrainJobConfig(BaseModel):
        snapshot_id: int
        max_frames: int | None

        def __getattr__(self, name: str) -> Any: ...

else:

    class _TrainJobBase(Input):
        model_config = ConfigDict(extra="forbid")

    TrainJobConfig = create_model(
        "TrainJobConfig",
        __base__=_TrainJobBase,
        __doc__="A training job's config: backseat.train.TrainConfig's job fields plus the data it reads.",
        snapshot_id=(Id, Field(description="the dataset snapshot to train on (must be ready)")),
        max_frames=(
            Annotated[int, Ge(10), Le(INT64_MAX)] | None,
            Field(None, description="use at most this many snapshot frames"),
        ),
        **_train_job_fields(),
    )


class JobCreate(Input):
    """Queue a training job; ``evaluate`` lists the evaluations to queue when it succeeds."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field("", max_length=200)
    preset: PresetName | None = Field(  # type: ignore[valid-type]
        None,
        description="fills config fields the request leaves out (GET /api/training-options lists them)",
    )
    config: TrainJobConfig
    evaluate: list[EvalSpec] = Field(default_factory=list, max_length=20)


class JobPublic(Public):
    id: int
    project_id: int
    kind: str
    status: str
    name: str
    config: dict[str, object]
    snapshot_id: int | None
    grid_id: int | None
    parent_id: int | None
    queue: str
    progress: float
    step: int
    total_steps: int
    epoch: int
    eta_s: float | None
    message: str
    cancel_requested: bool
    attempts: int
    max_attempts: int
    worker: str | None
    heartbeat_at: datetime | None
    checkpoint_step: int | None
    resumed_from_step: int | None
    result: dict[str, object]
    error: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    model_id: int | None = None
    evaluation_id: int | None = None


class JobsPublic(BaseModel):
    items: list[JobPublic]
    total: int


class JobMetricPublic(Public):
    id: int
    kind: str
    step: int
    epoch: int
    metrics: dict[str, object]
    created_at: datetime


class JobMetricsPublic(BaseModel):
    items: list[JobMetricPublic]
