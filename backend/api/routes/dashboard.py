"""The team dashboard's numbers: labeling progress, agreement between annotators, feedback
histograms (of a snapshot, or of one about to be made) and the evaluation leaderboard."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Query, Request
from pydantic import BaseModel, Field

from backend.api.deps import CurrentUser, SessionDep
from backend.api.routes.drives import storage_of
from backend.errors import ApiError
from backend.models import Evaluation
from backend.services import access, stats
from backend.services import feedback as feedback_service
from backend.services.labels import LabelFilter

router = APIRouter(tags=["dashboard"])


class AnnotatorProgress(BaseModel):
    user_id: int
    username: str
    synthetic: bool = Field(False, description="the synthetic backseat driver, not a person")
    labeled_frames: int
    labeled_minutes: float = Field(description="drive time covered by the annotator's current labels")
    drives_labeled: int
    drives_done: int = Field(description="drives with a completed labeling pass (labeled or not)")
    drives_assigned: int
    sessions: int = Field(
        description="sittings: label batches less than 30 min apart, over any passes and drives"
    )
    passes: int = Field(0, description="labeling passes with at least one stored batch")
    last_active: datetime | None


class DriveAnnotator(BaseModel):
    user_id: int
    username: str
    synthetic: bool = Field(False, description="the synthetic backseat driver, not a person")
    labeled_frames: int
    fraction: float
    completed: bool


class DriveProgress(BaseModel):
    drive_id: int
    name: str
    n_frames: int
    duration_s: float
    covered_frames: int = Field(description="frames labeled by at least one annotator")
    coverage: float
    n_annotators: int
    n_assigned: int
    annotators: list[DriveAnnotator]


class LabelSession(BaseModel):
    user_id: int
    username: str
    start: datetime
    end: datetime
    samples: int
    labeled_minutes: float
    drive_ids: list[int]
    imported: bool = Field(description="labels imported from a file, not recorded in the app")
    synthetic: bool = Field(False, description="labels by the synthetic backseat driver")


class TeamPublic(BaseModel):
    project_id: int
    annotators: list[AnnotatorProgress]
    drives: list[DriveProgress]
    sessions: list[LabelSession] = Field(description="batches closer than 30 min apart, oldest first")


class AgreementPair(BaseModel):
    a: str
    b: str
    n_frames: int = Field(description="frames both annotators labeled")
    pearson_r: float | None = Field(description="correlation of c")
    pearson_r_outside_eps: float | None = Field(description="correlation where one is beyond eps")
    feedback_sign_agreement: float | None = Field(description="share of frames with the same sign of f")
    direction_agreement: float | None
    mean_abs_diff_deg: float | None = Field(description="mean |c_a - c_b| in degrees")


class AgreementTimeline(BaseModel):
    t: list[float] = Field(description="start time (s) of each bin")
    frame: list[int] = Field(description="first frame of each bin")
    c_deg: dict[str, list[float | None]] = Field(description="annotator -> mean c per bin")
    spread_deg: list[float | None] = Field(description="mean std of c over annotators per bin")
    sign_disagreement: list[float | None] = Field(description="share of frames whose f signs differ")


class AgreementPublic(BaseModel):
    drive_id: int
    name: str
    n_frames: int
    annotators: list[str]
    synthetic: list[str] = Field([], description="those annotators that are the synthetic backseat driver")
    params: dict[str, object]
    pairs: list[AgreementPair]
    timeline: AgreementTimeline


class DriveFeedbackShare(BaseModel):
    drive_id: int | None
    name: str
    n: int
    positive: float
    negative: float


class FeedbackHistogramPublic(BaseModel):
    edges: list[float] = Field(description="bins + 1 edges over [-1, 1]")
    counts: list[int]
    n: int
    positive: float = Field(description="share of frames with f > 0")
    negative: float = Field(description="share of frames with f < 0")
    zero: float
    mean: float | None
    per_drive: list[DriveFeedbackShare]
    normalizer_deg: float | None = None


class Spread(BaseModel):
    mean: float
    std: float
    min: float
    max: float
    n: int


class LeaderboardRow(BaseModel):
    model_id: int
    model_name: str
    job_id: int | None
    grid_id: int | None
    snapshot_id: int | None
    created_at: datetime
    config: dict[str, object]
    val_loss: float | None
    cloning_error_deg: float | None
    simulator: str
    track: str
    evaluation_ids: list[int]
    n_trials: int
    metrics: dict[str, Spread | None] = Field(description="per trial metric, over all trials")


class LeaderboardGroup(BaseModel):
    simulator: str
    track: str
    config: dict[str, object]
    model_ids: list[int]
    time_lasted_s_over_runs: Spread = Field(description="spread of the runs' (seeds') mean time lasted")


class LeaderboardPublic(BaseModel):
    rows: list[LeaderboardRow] = Field(description="best mean time lasted first")
    groups: list[LeaderboardGroup]
    tracks: list[str]


Bins = Annotated[int, Query(ge=2, le=200)]


@router.get("/projects/{project_id}/team", response_model=TeamPublic)
def team(project_id: int, db: SessionDep, user: CurrentUser) -> TeamPublic:
    """Per annotator: labeled minutes, drives done, sessions; per drive: coverage and annotators."""
    project = access.require_project(db, user, project_id)
    return TeamPublic.model_validate(stats.team_progress(db, project=project))


@router.get("/drives/{drive_id}/agreement", response_model=AgreementPublic)
def agreement(
    drive_id: int,
    db: SessionDep,
    user: CurrentUser,
    setting: str = "default",
    version: int | None = None,
    max_points: Annotated[int, Query(ge=10, le=5000)] = 600,
) -> AgreementPublic:
    """Agreement of every pair of the drive's annotators and the per-frame disagreement on
    the drive's timeline (eps and normalizer from the feedback setting)."""
    drive = access.require_drive(db, user, drive_id)
    project = access.require_project(db, user, drive.project_id)
    s = feedback_service.get_setting(db, project, setting, version)
    return AgreementPublic.model_validate(
        stats.drive_agreement(db, drive=drive, params=s.params, max_points=max_points)
    )


@router.get("/projects/{project_id}/feedback-histogram", response_model=FeedbackHistogramPublic)
def feedback_histogram_preview(
    project_id: int,
    db: SessionDep,
    user: CurrentUser,
    drive_ids: Annotated[list[int] | None, Query(description="default: every drive")] = None,
    setting: str = "default",
    version: int | None = None,
    bins: Bins = 40,
    annotator_ids: Annotated[list[int] | None, Query(description="default: every annotator")] = None,
    review: Annotated[str, Query(pattern="^(all|approved|not_rejected)$")] = "all",
) -> FeedbackHistogramPublic:
    """The feedback distribution a snapshot of these drives (and labels) would have, before
    making it."""
    project = access.require_project(db, user, project_id)
    s = feedback_service.get_setting(db, project, setting, version)
    labels = LabelFilter(annotator_ids=annotator_ids, review=review)
    out = stats.preview_histogram(
        db, project=project, drive_ids=drive_ids, params=s.params, bins=bins, labels=labels
    )
    return FeedbackHistogramPublic.model_validate(out)


@router.get("/datasets/{dataset_id}/histogram", response_model=FeedbackHistogramPublic)
def dataset_histogram(
    dataset_id: int, request: Request, db: SessionDep, user: CurrentUser, bins: Bins = 40
) -> FeedbackHistogramPublic:
    """The distribution of the feedback frozen in the snapshot, overall and per drive."""
    snap = access.require_snapshot(db, user, dataset_id)
    if snap.status != "ready":
        raise ApiError(409, "conflict", f"dataset {dataset_id} is {snap.status}, not ready")
    out = stats.snapshot_histogram(storage_of(request), snap, bins=bins)
    out["normalizer_deg"] = snap.normalizer_deg
    return FeedbackHistogramPublic.model_validate(out)


@router.get("/leaderboard", response_model=LeaderboardPublic)
def leaderboard(
    db: SessionDep,
    user: CurrentUser,
    simulator: str | None = None,
    track: str | None = None,
    project_id: int | None = None,
) -> LeaderboardPublic:
    """Finished evaluations per model and track (trials pooled), and per configuration over
    its training runs (the paper's error bars): of the projects you are a member of, or of
    ``project_id``."""
    scope = access.project_scope(db, user, Evaluation.project_id, project_id)
    return LeaderboardPublic.model_validate(
        stats.leaderboard(db, simulator=simulator, track=track, scope=scope)
    )
