"""ORM models (SQLAlchemy 2 typed). Schema changes go through Alembic migrations;
a test checks that autogenerate finds no difference between the two."""

from __future__ import annotations

import enum
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    DateTime,
    Enum,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship
from sqlalchemy.types import TypeDecorator

from backseat.feedback import DEFAULT_DEVICE_RANGE_DEG

NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """Timezone-aware UTC datetimes on every database: SQLite stores no zone and hands back
    naive values, which would serialize without an offset (not RFC 3339)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)
    type_annotation_map = {datetime: UTCDateTime(), dict[str, Any]: JSON, list[int]: JSON}


class Role(enum.StrEnum):
    admin = "admin"
    annotator = "annotator"
    viewer = "viewer"


class User(Base):
    __tablename__ = "users"

    id: Mapped[int] = mapped_column(primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    role: Mapped[Role] = mapped_column(Enum(Role, native_enum=False, length=16), default=Role.annotator)
    is_active: Mapped[bool] = mapped_column(default=True)
    settings: Mapped[dict[str, Any]] = mapped_column(default=dict)

    @property
    def imported(self) -> bool:
        """Made for imported labels (backend.services.drives): no password, no login."""
        return bool((self.settings or {}).get("imported"))

    @property
    def synthetic(self) -> bool:
        """The synthetic backseat driver's account (backend.services.synthetic): no login."""
        return bool((self.settings or {}).get("synthetic"))

    """Per-user preferences (e.g. the labeling app's gamepad calibration)."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    tokens: Mapped[list[ApiToken]] = relationship(back_populates="user", cascade="all, delete-orphan")


class ApiToken(Base):
    """A bearer token for scripts. Only its SHA-256 is stored; the prefix identifies it in lists."""

    __tablename__ = "api_tokens"

    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(100))
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    prefix: Mapped[str] = mapped_column(String(16))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime | None] = mapped_column(default=None)
    revoked_at: Mapped[datetime | None] = mapped_column(default=None)
    last_used_at: Mapped[datetime | None] = mapped_column(default=None)

    user: Mapped[User] = relationship(back_populates="tokens")


class LoginThrottle(Base):
    """Failed logins counted under one key: a (username, client address) pair, or a client
    address alone (backend.services.login_throttle). Keyed by the username as typed, so a
    username nobody has behaves exactly like a real one."""

    __tablename__ = "login_throttles"

    key: Mapped[str] = mapped_column(String(200), primary_key=True)
    failures: Mapped[int] = mapped_column(Integer, default=0)
    last_failure_at: Mapped[datetime] = mapped_column(index=True)
    blocked_until: Mapped[datetime | None] = mapped_column(default=None)


class BrowserSession(Base):
    """A logged-in browser. The cookie carries a random token; the row keeps its hash and
    the CSRF token the browser must echo in a header on unsafe requests."""

    __tablename__ = "browser_sessions"

    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    csrf_token: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime] = mapped_column()

    user: Mapped[User] = relationship()


class Project(Base):
    __tablename__ = "projects"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    description: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    camera: Mapped[dict[str, Any] | None] = mapped_column(default=None)
    """The project's camera (:class:`backseat.cameras.ProjectCamera`, flat form); None: each
    import format's default."""

    members: Mapped[list[ProjectMember]] = relationship(
        back_populates="project", cascade="all, delete-orphan"
    )


class ProjectMember(Base):
    __tablename__ = "project_members"

    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), primary_key=True)
    role: Mapped[Role] = mapped_column(Enum(Role, native_enum=False, length=16), default=Role.annotator)

    project: Mapped[Project] = relationship(back_populates="members")
    user: Mapped[User] = relationship()


class Drive(Base):
    __tablename__ = "drives"

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(200))
    theta_max_deg: Mapped[float] = mapped_column(Float)
    """The vehicle's maximum steering angle; frames' theta is normalized by it."""
    fps: Mapped[float] = mapped_column(Float, default=0.0)
    n_frames: Mapped[int] = mapped_column(Integer, default=0)
    duration_s: Mapped[float] = mapped_column(Float, default=0.0)
    has_images: Mapped[bool] = mapped_column(default=False)
    source_format: Mapped[str] = mapped_column(String(32), default="backseat")
    storage_prefix: Mapped[str] = mapped_column(String(500), default="")
    meta: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    deleted_at: Mapped[datetime | None] = mapped_column(default=None)
    """Soft delete: drives with labels are never dropped, an admin can restore them."""

    frames: Mapped[list[Frame]] = relationship(
        back_populates="drive", cascade="all, delete-orphan", order_by="Frame.index"
    )


class Frame(Base):
    __tablename__ = "frames"
    __table_args__ = (UniqueConstraint("drive_id", "index", name="uq_frames_drive_index"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    drive_id: Mapped[int] = mapped_column(ForeignKey("drives.id", ondelete="CASCADE"))
    index: Mapped[int] = mapped_column(Integer)
    t: Mapped[float] = mapped_column(Float)
    theta: Mapped[float] = mapped_column(Float)
    """Demonstrated steering, normalized to [-1, 1] by the drive's theta_max_deg."""
    speed: Mapped[float] = mapped_column(Float, default=0.0)
    x: Mapped[float] = mapped_column(Float, default=0.0)
    y: Mapped[float] = mapped_column(Float, default=0.0)
    yaw: Mapped[float] = mapped_column(Float, default=0.0)
    image_key: Mapped[str | None] = mapped_column(String(500), default=None)

    drive: Mapped[Drive] = relationship(back_populates="frames")


Index("ix_frames_drive_t", Frame.drive_id, Frame.t)


# --- labeling, feedback, dataset snapshots -----------------------------------------------


class DriveAssignment(Base):
    """An admin assigned this drive to this annotator: it is in their labeling queue."""

    __tablename__ = "drive_assignments"

    drive_id: Mapped[int] = mapped_column(ForeignKey("drives.id", ondelete="CASCADE"), primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), primary_key=True)
    assigned_at: Mapped[datetime] = mapped_column(default=utcnow)


class LabelingPass(Base):
    """One annotator's pass over one drive, with the input device it declared."""

    __tablename__ = "labeling_passes"
    __table_args__ = (UniqueConstraint("drive_id", "user_id", "number", name="uq_labeling_passes_key"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    drive_id: Mapped[int] = mapped_column(ForeignKey("drives.id", ondelete="CASCADE"), index=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    number: Mapped[int] = mapped_column(Integer, default=1)
    """1, 2, ... per (drive, annotator): a later pass supersedes an earlier one frame by frame."""
    device: Mapped[dict[str, Any]] = mapped_column(default=dict)
    range_deg: Mapped[float | None] = mapped_column(Float, default=DEFAULT_DEVICE_RANGE_DEG)
    """Corrections beyond +-range_deg are refused; None (imported labels): no range check."""
    source: Mapped[str] = mapped_column(String(32), default="app")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    completed_at: Mapped[datetime | None] = mapped_column(default=None)
    # Kept current by each stored batch, so answering a batch costs the same in minute 1 and
    # minute 60 of a pass (counting them per batch grew with the pass).
    n_batches: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    max_seq: Mapped[int] = mapped_column(Integer, default=-1, server_default="-1")
    labeled_frames: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    """Frames whose current correction by this annotator comes from this pass."""
    review_status: Mapped[str | None] = mapped_column(String(16), default=None)
    """None (not reviewed), "approved" or "rejected" (back in the annotator's queue)."""
    review_comment: Mapped[str] = mapped_column(Text, default="", server_default="")
    reviewed_by: Mapped[int | None] = mapped_column(Integer, default=None)
    """The reviewer's user id (no foreign key: a plain ADD COLUMN on SQLite, see 0008)."""
    reviewed_at: Mapped[datetime | None] = mapped_column(default=None)


class LabelBatch(Base):
    """A batch of corrections as the client sent it; (pass, client batch id) makes retries idempotent."""

    __tablename__ = "label_batches"
    __table_args__ = (
        UniqueConstraint("pass_id", "client_batch_id", name="uq_label_batches_client_id"),
        UniqueConstraint("pass_id", "seq", name="uq_label_batches_seq"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    pass_id: Mapped[int] = mapped_column(ForeignKey("labeling_passes.id", ondelete="CASCADE"))
    client_batch_id: Mapped[str] = mapped_column(String(64))
    seq: Mapped[int] = mapped_column(Integer)
    n_samples: Mapped[int] = mapped_column(Integer)
    digest: Mapped[str] = mapped_column(String(64))
    received_at: Mapped[datetime] = mapped_column(default=utcnow)
    # The client's id of the take these samples belong to (one press of play while recording;
    # the labeling app sends its start time in ms), so "Undo last take" survives a reload.
    take: Mapped[int | None] = mapped_column(BigInteger, nullable=True, default=None)


class Correction(Base):
    """One correction sample. Never deleted: a newer sample for the same (drive, annotator,
    frame) clears ``current`` on the older one, which stays as history."""

    __tablename__ = "corrections"

    id: Mapped[int] = mapped_column(primary_key=True)
    batch_id: Mapped[int] = mapped_column(ForeignKey("label_batches.id", ondelete="CASCADE"))
    pass_id: Mapped[int] = mapped_column(ForeignKey("labeling_passes.id", ondelete="CASCADE"))
    drive_id: Mapped[int] = mapped_column(ForeignKey("drives.id", ondelete="CASCADE"))
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"))
    frame_index: Mapped[int] = mapped_column(Integer)
    c_deg: Mapped[float] = mapped_column(Float)
    client_t: Mapped[float] = mapped_column(Float, default=0.0)
    order_key: Mapped[int] = mapped_column(BigInteger)
    """pass number, batch seq and position packed so a larger key is the newer sample."""
    current: Mapped[bool] = mapped_column(default=True)


Index("ix_corrections_drive_user_frame", Correction.drive_id, Correction.user_id, Correction.frame_index)
Index("ix_corrections_drive_current", Correction.drive_id, Correction.current)
# The team dashboard's frames covered by a drive's annotators: COUNT(DISTINCT frame_index) of
# the current samples read from the index in order.
Index("ix_corrections_drive_current_frame", Correction.drive_id, Correction.current, Correction.frame_index)


class LabelEdit(Base):
    """An undo or a clear of one annotator's labels on a frame range. Nothing is deleted:
    the edit moves ``current`` between kept samples, and records which (``on``: samples made
    current, ``off``: samples made history) so that undoing it is one more edit."""

    __tablename__ = "label_edits"

    id: Mapped[int] = mapped_column(primary_key=True)
    drive_id: Mapped[int] = mapped_column(ForeignKey("drives.id", ondelete="CASCADE"), index=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(16))
    """"revert" (each frame back one version), "clear" (unlabeled) or "undo" (of an edit)."""
    start: Mapped[int] = mapped_column(Integer)
    end: Mapped[int] = mapped_column(Integer)
    changes: Mapped[dict[str, Any]] = mapped_column(default=dict)
    undoes: Mapped[int | None] = mapped_column(Integer, default=None)
    undone: Mapped[bool] = mapped_column(default=False)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class ReviewEvent(Base):
    """One review action on a labeling pass: approved, rejected or reopened (an approved pass
    sent back to review so that it can be edited). Kept as a log, so the pass's history says
    who approved it and who reopened it, after the pass's own fields moved on."""

    __tablename__ = "review_events"

    id: Mapped[int] = mapped_column(primary_key=True)
    pass_id: Mapped[int] = mapped_column(ForeignKey("labeling_passes.id", ondelete="CASCADE"), index=True)
    user_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), default=None)
    """Who did it (None once that account is deleted)."""
    action: Mapped[str] = mapped_column(String(16))
    """"approved", "rejected" or "reopened"."""
    comment: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class FeedbackSetting(Base):
    """Named, versioned feedback parameters of a project (a new version on every change)."""

    __tablename__ = "feedback_settings"
    __table_args__ = (UniqueConstraint("project_id", "name", "version", name="uq_feedback_settings_key"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(100))
    version: Mapped[int] = mapped_column(Integer, default=1)
    params: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), default=None)


class DatasetSnapshot(Base):
    """An immutable, named dataset: drives, label version, feedback parameters with the
    normalizer frozen in degrees, sampling and split. Files under ``storage_prefix``
    (``snapshots/<id>/``, see :mod:`backseat.snapshot`)."""

    __tablename__ = "dataset_snapshots"
    __table_args__ = (UniqueConstraint("project_id", "name", name="uq_dataset_snapshots_name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(100))
    params: Mapped[dict[str, Any]] = mapped_column(default=dict)
    """feedback params, drive ids, label_version, fps, split."""
    normalizer_deg: Mapped[float | None] = mapped_column(Float, default=None)
    n_frames: Mapped[int] = mapped_column(Integer, default=0)
    storage_prefix: Mapped[str] = mapped_column(String(500), default="")
    status: Mapped[str] = mapped_column(String(16), default="building")
    """building | ready | failed"""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), default=None)


# --- jobs, models, evaluations (worker/) -------------------------------------------------


class JobKind(enum.StrEnum):
    train = "train"
    evaluate = "evaluate"


class JobStatus(enum.StrEnum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"
    cancelled = "cancelled"


TERMINAL_JOB_STATUSES = (JobStatus.succeeded, JobStatus.failed, JobStatus.cancelled)


class Grid(Base):
    """An experiment grid: one request that queued many training jobs (losses x alpha x lr x
    seeds), each evaluated; its results are grouped by the axes that vary."""

    __tablename__ = "grids"

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), index=True)
    """The project whose members may see it (its dataset snapshot's project)."""
    name: Mapped[str] = mapped_column(String(200), default="")
    spec: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), default=None
    )
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Job(Base):
    """A training or evaluation job. The API reads this row; the worker keeps it current
    (Celery signals and the tasks' progress callbacks), never the Celery result backend."""

    __tablename__ = "jobs"

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), index=True)
    """The project whose members may see it (training: the snapshot's; evaluation: the model's)."""
    kind: Mapped[JobKind] = mapped_column(Enum(JobKind, native_enum=False, length=16))
    status: Mapped[JobStatus] = mapped_column(
        Enum(JobStatus, native_enum=False, length=16), default=JobStatus.queued, index=True
    )
    name: Mapped[str] = mapped_column(String(200), default="")
    config: Mapped[dict[str, Any]] = mapped_column(default=dict)
    """The validated job config (backend.schemas.jobs.TrainJobConfig / EvalJobConfig)."""
    snapshot_id: Mapped[int | None] = mapped_column(
        ForeignKey("dataset_snapshots.id", ondelete="SET NULL"), default=None, index=True
    )
    grid_id: Mapped[int | None] = mapped_column(
        ForeignKey("grids.id", ondelete="SET NULL"), default=None, index=True
    )
    parent_id: Mapped[int | None] = mapped_column(
        ForeignKey("jobs.id", ondelete="SET NULL"), default=None, index=True
    )
    """For an evaluation queued by a training job: that job."""
    queue: Mapped[str] = mapped_column(String(32), default="train")
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    """0..1."""
    step: Mapped[int] = mapped_column(Integer, default=0)
    total_steps: Mapped[int] = mapped_column(Integer, default=0)
    epoch: Mapped[int] = mapped_column(Integer, default=0)
    eta_s: Mapped[float | None] = mapped_column(Float, default=None)
    message: Mapped[str] = mapped_column(String(500), default="")
    cancel_requested: Mapped[bool] = mapped_column(default=False)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    """Times a worker has started this job (a redelivery or a sweep re-queue adds one)."""
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    celery_task_id: Mapped[str | None] = mapped_column(String(64), default=None)
    worker: Mapped[str | None] = mapped_column(String(200), default=None)
    """host:pid of the worker process running (or that last ran) the job."""
    heartbeat_at: Mapped[datetime | None] = mapped_column(default=None)
    dispatched_at: Mapped[datetime | None] = mapped_column(default=None)
    """When its Celery message was last (re)sent; None: at creation (created_at)."""
    checkpoint_step: Mapped[int | None] = mapped_column(Integer, default=None)
    """Step of the last checkpoint saved to storage (jobs/<id>/checkpoint.pt)."""
    resumed_from_step: Mapped[int | None] = mapped_column(Integer, default=None)
    result: Mapped[dict[str, Any]] = mapped_column(default=dict)
    error: Mapped[str | None] = mapped_column(Text, default=None)
    created_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), default=None
    )
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(default=None)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)


class JobMetric(Base):
    """Metric history of a job: step rows (throttled) and one row per epoch end."""

    __tablename__ = "job_metrics"

    id: Mapped[int] = mapped_column(primary_key=True)
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(16))
    """'step', 'epoch' or 'trial'."""
    step: Mapped[int] = mapped_column(Integer, default=0)
    epoch: Mapped[int] = mapped_column(Integer, default=0)
    metrics: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


Index("ix_job_metrics_job_id_id", JobMetric.job_id, JobMetric.id)


class TrainedModel(Base):
    """A trained policy registered by a training job; the artifact is Trainer.export's
    directory (model.pt + config.json) in storage."""

    __tablename__ = "models"

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), index=True)
    """The project whose members may see it (its training job's)."""
    name: Mapped[str] = mapped_column(String(200), default="")
    job_id: Mapped[int | None] = mapped_column(
        ForeignKey("jobs.id", ondelete="SET NULL"), default=None, unique=True
    )
    snapshot_id: Mapped[int | None] = mapped_column(Integer, default=None, index=True)
    grid_id: Mapped[int | None] = mapped_column(
        ForeignKey("grids.id", ondelete="SET NULL"), default=None, index=True
    )
    config: Mapped[dict[str, Any]] = mapped_column(default=dict)
    metrics: Mapped[dict[str, Any]] = mapped_column(default=dict)
    """Final epoch's validation metrics plus the per-epoch history."""
    artifact_key: Mapped[str] = mapped_column(String(500))
    code_version: Mapped[str] = mapped_column(String(100), default="")
    created_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), default=None
    )
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Evaluation(Base):
    """A model evaluated on one simulator and track for N trials."""

    __tablename__ = "evaluations"

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), index=True)
    """The project whose members may see it (its model's)."""
    model_id: Mapped[int] = mapped_column(ForeignKey("models.id", ondelete="CASCADE"), index=True)
    job_id: Mapped[int | None] = mapped_column(
        ForeignKey("jobs.id", ondelete="SET NULL"), default=None, unique=True
    )
    simulator: Mapped[str] = mapped_column(String(32))
    track: Mapped[str] = mapped_column(String(64))
    trials: Mapped[int] = mapped_column(Integer)
    seed: Mapped[int] = mapped_column(Integer, default=0)
    max_seconds: Mapped[float | None] = mapped_column(Float, default=None)
    summary: Mapped[dict[str, Any]] = mapped_column(default=dict)
    """Per metric: mean, std, min, max over trials (empty until the job succeeds)."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)

    trial_rows: Mapped[list[EvalTrial]] = relationship(
        back_populates="evaluation", cascade="all, delete-orphan", order_by="EvalTrial.trial"
    )


class EvalTrial(Base):
    __tablename__ = "eval_trials"
    __table_args__ = (UniqueConstraint("evaluation_id", "trial", name="uq_eval_trials_evaluation_trial"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    evaluation_id: Mapped[int] = mapped_column(ForeignKey("evaluations.id", ondelete="CASCADE"))
    trial: Mapped[int] = mapped_column(Integer)
    seed: Mapped[int] = mapped_column(BigInteger)
    time_lasted_s: Mapped[float] = mapped_column(Float)
    distance_m: Mapped[float] = mapped_column(Float)
    mean_abs_lateral_m: Mapped[float] = mapped_column(Float)
    interventions_per_km: Mapped[float] = mapped_column(Float)
    reason: Mapped[str] = mapped_column(String(32))
    result: Mapped[dict[str, Any]] = mapped_column(default=dict)
    """Every field of backseat.evaluate.TrialResult."""
    video_key: Mapped[str | None] = mapped_column(String(500), default=None)

    evaluation: Mapped[Evaluation] = relationship(back_populates="trial_rows")


class Round(Base):
    """One round of on-policy labeling (see :mod:`backend.services.rounds`): a snapshot of the
    chosen earlier rounds, a model trained on it (and, to compare, behavioral cloning on the
    same snapshot), that model evaluated, then driven on training tracks and its drives sent
    to labeling as round ``number``. The worker's ``backseat.round`` task moves it along."""

    __tablename__ = "rounds"
    __table_args__ = (UniqueConstraint("project_id", "number", name="uq_rounds_project_number"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), index=True)
    number: Mapped[int] = mapped_column(Integer)
    status: Mapped[JobStatus] = mapped_column(
        Enum(JobStatus, native_enum=False, length=16), default=JobStatus.running
    )
    step: Mapped[str] = mapped_column(String(16), default="train")
    """train (its jobs queued or running), rollouts, labeling, done."""
    spec: Mapped[dict[str, Any]] = mapped_column(default=dict)
    """The validated request (backend.schemas.RoundCreate)."""
    snapshot_id: Mapped[int | None] = mapped_column(
        ForeignKey("dataset_snapshots.id", ondelete="SET NULL"), default=None
    )
    train_job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), default=None)
    bc_job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), default=None)
    drive_ids: Mapped[list[int]] = mapped_column(default=list)
    """The rollouts saved as drives of this round."""
    message: Mapped[str] = mapped_column(String(500), default="")
    lease_until: Mapped[datetime | None] = mapped_column(default=None)
    """While a worker advances it (a duplicate message waits its turn)."""
    created_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), default=None
    )
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)


class DriveAlongTask(Base):
    """Work a live round queues (see :mod:`backend.services.drive_along_tasks`): drive along
    with the round's model on ``track`` / ``seed`` for ``minutes`` — by the annotator
    ``user_id``, or by the synthetic intervener preset ``intervener`` (the worker drives
    those). Saved drive-alongs that name the task add their drive time to ``driven_s``; the
    task is complete once that reaches its minutes."""

    __tablename__ = "drive_along_tasks"
    __table_args__ = (UniqueConstraint("round_id", "position", name="uq_drive_along_tasks_round_position"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    round_id: Mapped[int] = mapped_column(ForeignKey("rounds.id", ondelete="CASCADE"), index=True)
    project_id: Mapped[int] = mapped_column(ForeignKey("projects.id", ondelete="CASCADE"), index=True)
    position: Mapped[int] = mapped_column(Integer)
    """0, 1, ... within the round (makes creating a round's tasks idempotent)."""
    user_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="CASCADE"), default=None, index=True
    )
    intervener: Mapped[str | None] = mapped_column(String(32), default=None)
    """The synthetic intervener's preset driving it instead of a person (None: a person's)."""
    model_id: Mapped[int | None] = mapped_column(ForeignKey("models.id", ondelete="SET NULL"), default=None)
    track: Mapped[str] = mapped_column(String(32))
    seed: Mapped[int] = mapped_column(Integer)
    """The track's seed (from the training split: never a track models are evaluated on)."""
    minutes: Mapped[float] = mapped_column(Float)
    driven_s: Mapped[float] = mapped_column(Float, default=0.0)
    drive_ids: Mapped[list[int]] = mapped_column(default=list)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    completed_at: Mapped[datetime | None] = mapped_column(default=None)
