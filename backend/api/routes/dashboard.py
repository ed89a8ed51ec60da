"""The team dashboard's numbers: labeling progress, agreement between annotators, feedback
histograms (of a snapshot, or of one about to be made) and the evaluation leaderboard."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request

from backend.api.deps import CurrentUser, SessionDep
from backend.api.routes.drives import storage_of
from backend.errors import ApiError
from backend.models import Evaluation
from backend.schemas.base import Id, Index
from backend.schemas.dashboard import AgreementPublic, FeedbackHistogramPublic, LeaderboardPublic, TeamPublic
from backend.services import access, histograms, progress
from backend.services import agreement as agreement_service
from backend.services import feedback as feedback_service
from backend.services import leaderboard as leaderboard_service
from backend.services.labels import LabelFilter

router = APIRouter(tags=["dashboard"])


Bins = Annotated[int, Query(ge=2, le=200)]


@router.get("/projects/{project_id}/team", response_model=TeamPublic)
def team(project_id: Id, db: SessionDep, user: CurrentUser) -> TeamPublic:
    """Per annotator: labeled minutes, drives done, sessions; per drive: coverage and annotators."""
    project = access.require_project(db, user, project_id)
    return progress.team_progress(db, project=project)


@router.get("/drives/{drive_id}/agreement", response_model=AgreementPublic)
def agreement(
    drive_id: Id,
    db: SessionDep,
    user: CurrentUser,
    setting: str = "default",
    version: Index | None = None,
    max_points: Annotated[int, Query(ge=10, le=5000)] = 600,
) -> AgreementPublic:
    """Agreement of every pair of the drive's annotators and the per-frame disagreement on
    the drive's timeline (eps and normalizer from the feedback setting)."""
    drive = access.require_drive(db, user, drive_id)
    project = access.require_project(db, user, drive.project_id)
    s = feedback_service.get_setting(db, project, setting, version)
    return agreement_service.drive_agreement(db, drive=drive, params=s.params, max_points=max_points)


@router.get("/projects/{project_id}/feedback-histogram", response_model=FeedbackHistogramPublic)
def feedback_histogram_preview(
    project_id: Id,
    db: SessionDep,
    user: CurrentUser,
    drive_ids: Annotated[list[Id] | None, Query(description="default: every drive")] = None,
    setting: str = "default",
    version: Index | None = None,
    bins: Bins = 40,
    annotator_ids: Annotated[list[Id] | None, Query(description="default: every annotator")] = None,
    review: Annotated[str, Query(pattern="^(all|approved|not_rejected)$")] = "all",
    include_synthetic: Annotated[
        bool, Query(description="also the synthetic backseat driver's labels, as in a snapshot")
    ] = False,
) -> FeedbackHistogramPublic:
    """The feedback distribution a snapshot of these drives (and labels) would have, before
    making it."""
    project = access.require_project(db, user, project_id)
    s = feedback_service.get_setting(db, project, setting, version)
    labels = LabelFilter(annotator_ids=annotator_ids, review=review, include_synthetic=include_synthetic)
    return histograms.preview_histogram(
        db, project=project, drive_ids=drive_ids, params=s.params, bins=bins, labels=labels
    )


@router.get("/datasets/{dataset_id}/histogram", response_model=FeedbackHistogramPublic)
def dataset_histogram(
    dataset_id: Id, request: Request, db: SessionDep, user: CurrentUser, bins: Bins = 40
) -> FeedbackHistogramPublic:
    """The distribution of the feedback frozen in the snapshot, overall and per drive."""
    snap = access.require_snapshot(db, user, dataset_id)
    if snap.status != "ready":
        raise ApiError(409, "conflict", f"dataset {dataset_id} is {snap.status}, not ready")
    return histograms.snapshot_histogram(storage_of(request), snap, bins=bins)


@router.get("/leaderboard", response_model=LeaderboardPublic)
def leaderboard(
    db: SessionDep,
    user: CurrentUser,
    simulator: str | None = None,
    track: str | None = None,
    project_id: Id | None = None,
) -> LeaderboardPublic:
    """Finished evaluations per model and track (trials pooled), and per configuration over
    its training runs (the paper's error bars): of the projects you are a member of, or of
    ``project_id``."""
    scope = access.project_scope(db, user, Evaluation.project_id, project_id)
    return leaderboard_service.leaderboard(db, simulator=simulator, track=track, scope=scope)
