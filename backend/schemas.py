"""Request and response bodies, named by role (Create / Update / Public)."""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, create_model, field_validator

from backend.models import Role
from backseat import losses as _losses
from backseat import nets as _nets
from backseat import presets as _presets
from backseat.sim import tracks as _tracks


class Public(BaseModel):
    model_config = ConfigDict(from_attributes=True)


class FieldError(BaseModel):
    field: str = Field(description="where the problem is, e.g. body.epochs or a file/row/field")
    message: str


class ErrorDetail(BaseModel):
    code: str = Field(description="machine-readable, e.g. not_found, validation_error, csrf_failed")
    message: str
    details: list[FieldError] = []


class ErrorResponse(BaseModel):
    """The body of every error response."""

    error: ErrorDetail


class LoginRequest(BaseModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=256)


class UserPublic(Public):
    id: int
    username: str
    role: Role
    is_active: bool
    imported: bool = Field(
        False,
        description="an account made for imported labels: nobody can log in as it until it gets a password",
    )
    synthetic: bool = Field(False, description="the synthetic backseat driver's account, not a person")


class UsersPublic(BaseModel):
    items: list[UserPublic]


class UserCreate(BaseModel):
    username: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")
    password: str = Field(min_length=8, max_length=256)
    role: Role = Role.annotator


class UserUpdate(BaseModel):
    role: Role | None = None
    is_active: bool | None = None
    password: str | None = Field(None, min_length=8, max_length=256)


class ApiTokenCreate(BaseModel):
    name: str = Field(min_length=1, max_length=100)
    # Not nullable: a token that never expires is refused. The maximum is a server setting,
    # so the service checks it (backend.services.users.create_api_token).
    expires_in_days: float = Field(
        None,  # type: ignore[assignment]
        gt=0,
        description="days until the token expires; omitted: the server's maximum "
        "(BACKSEAT_API_TOKEN_MAX_DAYS, 90 by default). More than the maximum is refused: every token expires",
    )


class ApiTokenPublic(Public):
    id: int
    name: str
    prefix: str
    created_at: datetime
    expires_at: datetime = Field(
        description="every token expires (at most BACKSEAT_API_TOKEN_MAX_DAYS after it was made)"
    )
    revoked_at: datetime | None
    last_used_at: datetime | None


class ApiTokenCreated(ApiTokenPublic):
    token: str = Field(description="shown once; store it now")


class ApiTokensPublic(BaseModel):
    items: list[ApiTokenPublic]


class ProjectPublic(Public):
    id: int
    name: str
    description: str
    created_at: datetime


class ProjectsPublic(BaseModel):
    items: list[ProjectPublic]


class ComponentHealth(BaseModel):
    ok: bool
    detail: str


class HealthPublic(BaseModel):
    status: Literal["ok", "degraded"] = Field(description="ok when every component is ok, else degraded")
    version: str
    components: dict[str, ComponentHealth]


# --- jobs, models, evaluations, grids (worker/) -------------------------------------------

Simulator = Literal["lanefollow", "carracing"]
TRACKS = _tracks.track_names()
"""Tracks of the built-in simulator (backseat.sim.env.make_track)."""


class EvalSpec(BaseModel):
    """Where and how long to evaluate a model."""

    model_config = ConfigDict(extra="forbid")

    simulator: Simulator = Field("lanefollow", description="built-in LaneFollow-v0, or CarRacing-v3 (Box2D)")
    track: str = Field(
        "paper-like",
        validate_default=True,
        description=f"built-in simulator: one of {', '.join(TRACKS)}; CarRacing: 'carracing'",
    )
    track_seed: int | None = Field(
        None, ge=0, description="a fixed track; null: a new eval-split track per trial"
    )
    trials: int = Field(8, ge=1, le=100, description="independent trials (the paper: 8)")
    seed: int = Field(0, ge=0, description="spawns the per-trial seeds")
    max_seconds: float | None = Field(None, gt=0, le=3600, description="cap on each trial (s)")
    video: bool = Field(True, description="record a VP8 .webm per trial")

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
        if f.default_factory is not dataclasses.MISSING:
            kw["default_factory"] = f.default_factory
        else:
            kw["default"] = f.default
        out[f.name] = (types.get(f.name, hints[f.name]), Field(**kw))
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
    TrainJobConfig = create_model(
        "TrainJobConfig",
        __config__=ConfigDict(extra="forbid"),
        __doc__="A training job's config: backseat.train.TrainConfig's job fields plus the data it reads.",
        snapshot_id=(int, Field(ge=1, description="the dataset snapshot to train on (must be ready)")),
        max_frames=(int | None, Field(None, ge=10, description="use at most this many snapshot frames")),
        **_train_job_fields(),
    )


EVAL_PRESETS: dict[str, dict[str, object]] = {name: p.evaluate for name, p in _presets.PRESETS.items()}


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
    name: str
    description: str
    kind: Literal["number", "integer", "boolean", "text", "list"]
    default: Any = None
    optional: bool = Field(description="empty means 'none' / the default rule in the description")
    minimum: float | None = None
    exclusive_minimum: float | None = None
    maximum: float | None = None


class TrainingOptionsPublic(BaseModel):
    """What the job form offers: presets, losses with their hyperparameters, networks, tracks,
    and every TrainJobConfig field with its help text, default and bounds."""

    presets: list[TrainingPresetPublic]
    fields: list[TrainingFieldPublic]
    losses: list[TrainingLossPublic]
    nets: list[TrainingNetPublic]
    tracks: list[str]


class JobCreate(BaseModel):
    """Queue a training job; ``evaluate`` lists the evaluations to queue when it succeeds."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field("", max_length=200)
    preset: PresetName | None = Field(  # type: ignore[valid-type]
        None,
        description="fills config fields the request leaves out (GET /api/training-options lists them)",
    )
    config: TrainJobConfig
    evaluate: list[EvalSpec] = Field(default_factory=list, max_length=20)


class EvaluationCreate(EvalSpec):
    preset: PresetName | None = None  # type: ignore[valid-type]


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


class ModelPublic(Public):
    id: int
    project_id: int
    name: str
    job_id: int | None
    snapshot_id: int | None
    grid_id: int | None
    config: dict[str, object]
    metrics: dict[str, object]
    artifact_key: str
    code_version: str
    created_at: datetime
    evaluations: list[EvaluationPublic] = Field(default_factory=list)


class ModelsPublic(BaseModel):
    items: list[ModelPublic]


class GridAxes(BaseModel):
    model_config = ConfigDict(extra="forbid")

    loss: list[TrainLoss] = Field(default_factory=list, max_length=10)  # type: ignore[valid-type]
    alpha: list[float] = Field(default_factory=list, max_length=20)
    lr: list[float] = Field(default_factory=list, max_length=20)
    threshold: list[bool] = Field(default_factory=list, max_length=2)
    seed: list[int] = Field(default_factory=list, max_length=20)


class GridCreate(BaseModel):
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


# --- drives, frames, labeling, feedback, datasets (issue 5) ---


class ThumbnailsPublic(BaseModel):
    url: str
    every: int = Field(description="thumbnail k shows frame k * every")
    count: int
    width: int
    height: int


class DrivePublic(Public):
    id: int
    project_id: int
    name: str
    theta_max_deg: float
    fps: float
    n_frames: int
    duration_s: float
    has_images: bool
    source_format: str
    created_at: datetime
    deleted_at: datetime | None
    meta: dict[str, Any] = {}


class DrivesPublic(BaseModel):
    items: list[DrivePublic]


class DriveImportProgress(BaseModel):
    """One line of the NDJSON stream of POST .../drives?stream=true."""

    # every line carries every field (null where unused): say so in the schema clients generate from
    model_config = ConfigDict(json_schema_serialization_defaults_required=True)

    stage: str = Field(
        description="unpack | telemetry | frames | chunks | upload | rows | labels | done | error. "
        "Each long stage reports at its start (done 0), every few percent or ~0.25 s, and at its end"
    )
    done: int = Field(0, description="items of the stage done so far (members, rows, frames, files)")
    total: int = Field(0, description="items of the stage; 0 when not known yet")
    drive: DrivePublic | None = None
    error: ErrorDetail | None = None


class FramePublic(BaseModel):
    index: int
    t: float
    theta: float
    speed: float
    x: float
    y: float
    yaw: float


class FramesPublic(BaseModel):
    drive_id: int
    start: int
    items: list[FramePublic]


class ChunkPublic(BaseModel):
    index: int
    start: int = Field(description="first frame index in the chunk")
    count: int
    bytes: int
    offsets: list[int] = Field(
        description="count + 1 byte offsets: frame start+i is bytes [offsets[i], offsets[i+1])"
    )
    etag: str
    url: str


class ChunkIndexPublic(BaseModel):
    drive_id: int
    n_frames: int
    fps: float
    chunk_frames: int
    chunks: list[ChunkPublic]
    thumbnails: ThumbnailsPublic


class AssignmentCreate(BaseModel):
    user_id: int


class AssignmentPublic(BaseModel):
    drive_id: int
    user_id: int
    username: str
    assigned_at: datetime


class AssignmentsPublic(BaseModel):
    items: list[AssignmentPublic]


class MemberUpsert(BaseModel):
    user_id: int
    role: Role = Role.annotator


class MemberPublic(BaseModel):
    user_id: int
    username: str
    role: Role


class MembersPublic(BaseModel):
    items: list[MemberPublic]


class ProjectCreate(BaseModel):
    name: str = Field(min_length=1, max_length=100)
    description: str = ""


class InputSettings(BaseModel):
    """The labeling app's per-annotator input calibration."""

    device: Literal["gamepad", "wheel", "keyboard", "mouse"] = "gamepad"
    axis: int = Field(0, ge=0, le=15)
    invert: bool = False
    dead_zone: float = Field(0.05, ge=0, lt=1)
    gain: float = Field(1.0, gt=0, le=10)
    range_deg: float = Field(22.0, gt=0, le=90, description="degrees of correction at full deflection")


class PassCreate(BaseModel):
    device: InputSettings = Field(default_factory=InputSettings)


class PassPublic(Public):
    id: int
    drive_id: int
    user_id: int
    number: int
    device: dict[str, Any]
    range_deg: float | None
    source: str
    created_at: datetime
    completed_at: datetime | None
    review_status: Literal["approved", "rejected"] | None = None
    review_comment: str = ""
    reviewed_at: datetime | None = None


class PassesPublic(BaseModel):
    items: list[PassPublic]


class CorrectionSample(BaseModel):
    frame: int = Field(ge=0, description="frame index in the drive")
    c_deg: float = Field(
        description="correction in degrees, |c_deg| <= the pass's range_deg; + = steer more right"
    )
    client_t: float = Field(0.0, description="client clock (seconds) when sampled; stored, not interpreted")


class CorrectionBatch(BaseModel):
    batch_id: str = Field(
        min_length=1, max_length=64, description="client-chosen unique id (a UUID); the retry key"
    )
    seq: int = Field(ge=0, description="0, 1, 2, ... per pass in sending order; newer seq wins per frame")
    samples: list[CorrectionSample] = Field(max_length=2000)


class BatchResult(BaseModel):
    pass_id: int
    batch_id: str
    seq: int
    accepted: int = Field(
        description="samples stored by this batch (also on a duplicate: the original count)"
    )
    duplicate: bool = Field(description="true: this batch id was stored before; nothing new was written")
    superseded: int = Field(description="older current samples this batch replaced (kept as history)")
    last_seq: int = Field(description="highest seq the server holds for the pass")
    missing_seqs: list[int] = Field(description="seqs below last_seq never received (resend them), first 100")
    received_at: datetime
    pass_labeled_frames: int


class CoveragePublic(BaseModel):
    user_id: int
    username: str
    labeled_frames: int
    n_frames: int
    fraction: float
    completed: bool


class DriveCoveragePublic(BaseModel):
    drive_id: int
    items: list[CoveragePublic]


class QueueItem(BaseModel):
    drive: DrivePublic
    labeled_frames: int
    fraction: float
    completed: bool = Field(description="completed, and not sent back by a reviewer")
    assigned_at: datetime
    review_status: Literal["approved", "rejected"] | None = Field(
        None, description="the review of the latest completed pass"
    )
    review_comment: str = ""
    synthetic_labels: bool = Field(False, description="the synthetic backseat driver has labeled the drive")


class QueuePublic(BaseModel):
    items: list[QueueItem]


class LabelsPublic(BaseModel):
    drive_id: int
    annotators: dict[str, list[float | None]] = Field(
        description="username -> per-frame current c_deg (null: unlabeled)"
    )


class CorrectionHistoryItem(BaseModel):
    frame: int
    c_deg: float
    client_t: float
    pass_number: int
    seq: int
    current: bool
    username: str


class LabelHistoryPublic(BaseModel):
    drive_id: int
    items: list[CorrectionHistoryItem]


class FeedbackParams(BaseModel):
    """How feedback is computed from corrections: the one model the API, the feedback service
    and snapshots validate with."""

    model_config = ConfigDict(extra="forbid")

    eps_deg: float = Field(5.0, ge=0, description="tolerance in degrees")
    normalize: Literal["max", "authors"] | Annotated[float, Field(gt=0, strict=True)] = Field(
        "max", description="'max' (largest |c| in the scope), 'authors' (fixed 22°) or degrees"
    )
    scope: Literal["dataset", "drive", "annotator"] = "dataset"
    aggregate: Literal["mean", "median"] = "mean"


class FeedbackSettingCreate(BaseModel):
    name: str = Field("default", min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.-]+$")
    params: FeedbackParams


class FeedbackSettingPublic(Public):
    id: int | None
    project_id: int
    name: str
    version: int
    params: dict[str, Any]
    created_at: datetime | None


class FeedbackSettingsPublic(BaseModel):
    items: list[FeedbackSettingPublic]


class FrameFeedback(BaseModel):
    frame: int
    theta: float
    c_deg: float = Field(description="aggregated over annotators")
    f: float


class DriveFeedbackPublic(BaseModel):
    drive_id: int
    setting: str
    setting_version: int
    params: dict[str, Any]
    normalizer_deg: float | None = Field(description="the normalizer in degrees actually used")
    label_version: int
    items: list[FrameFeedback]


class SplitParams(BaseModel):
    val_frac: float = Field(0.15, ge=0, lt=1)
    how: Literal["blocks", "random"] = "blocks"
    seed: int = 0


class LabelSelection(BaseModel):
    """Which labels a snapshot takes: some annotators only, and/or only reviewed passes."""

    annotator_ids: list[int] | None = Field(None, description="default: every annotator")
    review: Literal["all", "approved", "not_rejected"] = Field(
        "all", description="all passes, only approved ones, or all but rejected ones"
    )


class DatasetCreate(BaseModel):
    name: str = Field(min_length=1, max_length=100)
    drive_ids: list[int] | None = Field(None, description="default: every labeled drive of the project")
    rounds: list[int] | None = Field(
        None,
        description="only drives of these rounds (0: demonstrations and imports; k: rollouts); default: all",
    )
    feedback_setting: str = "default"
    feedback_version: int | None = Field(None, description="default: the latest version")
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


class DeleteResult(BaseModel):
    drive_id: int
    deleted: Literal["soft", "hard"] = Field(description="soft: has labels, restorable by an admin")


class ReviewCreate(BaseModel):
    status: Literal["approved", "rejected"]
    comment: str = Field("", max_length=2000, description="required when rejecting: what to fix")


class ReviewItem(BaseModel):
    pass_id: int
    pass_number: int
    drive_id: int
    drive_name: str
    n_frames: int
    user_id: int
    username: str
    labeled_frames: int = Field(description="frames whose current label comes from this pass")
    completed_at: datetime
    review_status: Literal["approved", "rejected"] | None
    review_comment: str
    reviewed_at: datetime | None


class ReviewsPublic(BaseModel):
    items: list[ReviewItem]


class LabelEditCreate(BaseModel):
    kind: Literal["revert", "clear"] = Field(
        description="revert: each frame back to its previous label; clear: unlabeled"
    )
    start: int = Field(ge=0)
    end: int = Field(ge=0, description="inclusive")


class LabelEditPublic(Public):
    id: int
    drive_id: int
    kind: str
    start: int
    end: int
    changed_frames: int
    undoes: int | None
    created_at: datetime


class BulkAssign(BaseModel):
    drive_ids: list[int] = Field(min_length=1, max_length=10000)
    user_ids: list[int] = Field(min_length=1, max_length=1000)
    k: int = Field(1, ge=1, description="annotators per drive (overlap, for agreement)")


class BulkAssignPublic(BaseModel):
    created: list[AssignmentPublic]
    kept: int = Field(description="drives that already had k of these annotators")
