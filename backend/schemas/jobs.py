"""Training jobs: the job config (read from backseat.train.TrainConfig), where to evaluate
the model it makes, and the job rows."""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Annotated, Any, Literal

from annotated_types import Ge, Le
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationInfo,
    create_model,
    field_validator,
    model_validator,
)

from backend.schemas.base import INT64_MAX, Id, Input, Public
from backend.schemas.fields import model_fields
from backseat import losses as _losses
from backseat import nets as _nets
from backseat import presets as _presets
from backseat.eval_spec import RECORDED_SIMULATORS as RECORDED_SIMULATORS
from backseat.eval_spec import EvalSettings, Simulator
from backseat.sim import tracks as _tracks
from backseat.train import JOB_FIELDS, TrainConfig

TRACKS = _tracks.track_names()
"""Tracks of the built-in simulator (backseat.sim.env.make_track)."""
if TYPE_CHECKING:  # built at run time from the track registry; to mypy a str
    TrackName = str
else:
    TrackName = Literal[tuple([*TRACKS, "carracing"])]


class _EvalSpecBase(Input):
    model_config = ConfigDict(extra="forbid")

    @field_validator("track", check_fields=False)
    @classmethod
    def _check_track(cls, track: str, info: ValidationInfo) -> str:
        simulator = info.data.get("simulator", "lanefollow")
        if simulator == "carracing":
            return "carracing"
        if track not in TRACKS:
            raise ValueError(f"{track!r} is not one of {list(TRACKS)}")
        return track


def _eval_fields() -> dict[str, Any]:
    out = model_fields(EvalSettings)
    typ, info = out["track"]
    info.validate_default = True  # "paper-like" checked like a given track
    out["track"] = (TrackName, info)
    return out


if TYPE_CHECKING:  # built at run time from backseat.eval_spec.EvalSettings
    _CORE: Any = None  # each default is the core's

    class EvalSpec(Input):
        simulator: Simulator = _CORE
        track: str = _CORE
        track_seed: int | None = _CORE
        trials: int = _CORE
        seed: int = _CORE
        max_seconds: float | None = _CORE
        snapshot_id: int | None = _CORE
        split: Literal["validation", "all"] = _CORE
        video: bool = _CORE
        video_trials: int = _CORE

else:
    EvalSpec = create_model(
        "EvalSpec",
        __base__=_EvalSpecBase,
        __doc__="Where and how long to evaluate a model.",
        **_eval_fields(),
    )


TrainLoss = Literal[tuple([*_losses.REGISTRY, "fnet"])]  # type: ignore[valid-type]
NetName = Literal[tuple(_nets.NET_DEFAULTS)]  # type: ignore[valid-type]
PresetName = Literal[tuple(_presets.PRESETS)]  # type: ignore[valid-type]


if TYPE_CHECKING:  # built at run time from TrainConfig; mypy sees its job-level fields and Any

    class TrainJobConfig(BaseModel):
        snapshot_id: int
        max_frames: int | None
        processes: int

        def train_config(self) -> TrainConfig: ...
        def __getattr__(self, name: str) -> Any: ...

else:

    class _TrainJobBase(Input):
        model_config = ConfigDict(extra="forbid")

        def train_config(self) -> TrainConfig:
            """The core's config of these settings: the one place the learning rate's default
            (the network's) is resolved; a job row stores its ``settings_dict()``."""
            return TrainConfig.from_dict(self.model_dump(include=set(JOB_FIELDS)))

        @model_validator(mode="after")
        def _batch_splits(self) -> Any:
            if self.batch_size % self.processes:
                raise ValueError(
                    f"processes={self.processes} must divide batch_size={self.batch_size}: each "
                    "process takes an equal share of every batch"
                )
            return self

    TrainJobConfig = create_model(
        "TrainJobConfig",
        __base__=_TrainJobBase,
        __doc__="A training job's config: backseat.train.TrainConfig's job fields plus the data it reads.",
        snapshot_id=(Id, Field(description="the dataset snapshot to train on (must be ready)")),
        max_frames=(
            Annotated[int, Ge(10), Le(INT64_MAX)] | None,
            Field(None, description="use at most this many snapshot frames"),
        ),
        processes=(
            Annotated[int, Ge(1), Le(64)],
            Field(
                1,
                description="train on this many processes (one per GPU where the worker has GPUs), "
                "with PyTorch DistributedDataParallel; each takes an equal share of every batch",
            ),
        ),
        **model_fields(TrainConfig, JOB_FIELDS),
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


def _recorded_eval_fields() -> dict[str, Any]:
    """An EvalSpec as a job row holds it: the track is also a recorded one
    ('snapshot-5-validation'), so any text."""
    return model_fields(EvalSettings, stored=True)


if TYPE_CHECKING:  # built at run time like TrainJobConfig and EvalSpec

    class EvalRecord(EvalSpec): ...

    class TrainJobRecord(TrainJobConfig):
        evaluate: list[EvalRecord]

    class EvalJobRecord(EvalSpec):
        model_id: int
        evaluation_id: int | None
        max_frames: int | None
        camera_warnings: dict[str, str]

else:
    EvalRecord = create_model(
        "EvalRecord",
        __base__=Public,
        __doc__="An evaluation a training job queues when it succeeds (an EvalSpec as stored).",
        **_recorded_eval_fields(),
    )
    TrainJobRecord = create_model(
        "TrainJobRecord",
        __base__=Public,
        __doc__=(
            "A training job's stored config: its TrainConfig settings resolved when it was created "
            "(lr is the rate it trains at, the preset applied), its data and its evaluations."
        ),
        # every field has a default: a row made outside the service may hold an empty config
        snapshot_id=(int | None, Field(None, description="the dataset snapshot it trains on")),
        max_frames=(int | None, Field(None, description="use at most this many snapshot frames")),
        processes=(int, Field(1, description="the processes it trains on (DistributedDataParallel)")),
        **model_fields(TrainConfig, JOB_FIELDS, stored=True),
        evaluate=(list[EvalRecord], Field(default_factory=list)),
    )
    EvalJobRecord = create_model(
        "EvalJobRecord",
        __base__=Public,
        __doc__="An evaluation job's stored config: the model, the evaluation row and its EvalSpec.",
        model_id=(int, Field(description="the model evaluated")),
        evaluation_id=(int | None, Field(None, description="the evaluation row it fills")),
        **_recorded_eval_fields(),
        max_frames=(int | None, Field(None, description="offline / replay: the cap of the model's job")),
        camera_warnings=(
            dict[str, str],
            Field(default_factory=dict, description="drive id -> a camera the model was not trained on"),
        ),
    )


def _config_kind(v: Any) -> str:
    """Which record a job's config is: an evaluation's names its model."""
    if isinstance(v, dict):
        return "evaluate" if "model_id" in v else "train"
    return "evaluate" if isinstance(v, EvalJobRecord) else "train"


JobConfig = Annotated[
    Annotated[TrainJobRecord, Tag("train")] | Annotated[EvalJobRecord, Tag("evaluate")],
    Discriminator(_config_kind),
]


class JobPublic(Public):
    id: int
    project_id: int
    kind: str
    status: str
    name: str
    config: JobConfig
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
