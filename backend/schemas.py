"""Request and response bodies, named by role (Create / Update / Public)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from backend.models import Role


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
    expires_in_days: float | None = Field(90, gt=0, le=3650, description="null: never expires")


class ApiTokenPublic(Public):
    id: int
    name: str
    prefix: str
    created_at: datetime
    expires_at: datetime | None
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

    stage: str = Field(description="unpack | frames | telemetry | upload | rows | done | error")
    done: int = 0
    total: int = 0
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
    offsets: list[int] = Field(description="count + 1 byte offsets: frame start+i is bytes [offsets[i], offsets[i+1])")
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


class PassesPublic(BaseModel):
    items: list[PassPublic]


class CorrectionSample(BaseModel):
    frame: int = Field(ge=0, description="frame index in the drive")
    c_deg: float = Field(description="correction in degrees, |c_deg| <= the pass's range_deg; + = steer more right")
    client_t: float = Field(0.0, description="client clock (seconds) when sampled; stored, not interpreted")


class CorrectionBatch(BaseModel):
    batch_id: str = Field(min_length=1, max_length=64, description="client-chosen unique id (a UUID); the retry key")
    seq: int = Field(ge=0, description="0, 1, 2, ... per pass in sending order; newer seq wins per frame")
    samples: list[CorrectionSample] = Field(max_length=2000)


class BatchResult(BaseModel):
    pass_id: int
    batch_id: str
    seq: int
    accepted: int = Field(description="samples stored by this batch (also on a duplicate: the original count)")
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
    completed: bool
    assigned_at: datetime


class QueuePublic(BaseModel):
    items: list[QueueItem]


class LabelsPublic(BaseModel):
    drive_id: int
    annotators: dict[str, list[float | None]] = Field(description="username -> per-frame current c_deg (null: unlabeled)")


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
    eps_deg: float = Field(5.0, ge=0)
    normalize: Literal["max", "authors"] | float = "max"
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


class DatasetCreate(BaseModel):
    name: str = Field(min_length=1, max_length=100)
    drive_ids: list[int] | None = Field(None, description="default: every labeled drive of the project")
    feedback_setting: str = "default"
    feedback_version: int | None = Field(None, description="default: the latest version")
    fps: float | None = Field(2.0, description="training sampling rate; null keeps every labeled frame")
    split: SplitParams = Field(default_factory=SplitParams)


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
