"""Feedback: a project's named, versioned settings and per-frame feedback computed by the
core from the stored corrections (always from the current labels: recomputed on demand)."""

from __future__ import annotations

from fastapi import APIRouter, Query
from sqlalchemy import select

from backend.api.deps import CurrentUser, SessionDep
from backend.models import FeedbackSetting, Role
from backend.schemas.base import Id, Index
from backend.schemas.feedback import (
    DriveFeedbackPublic,
    FeedbackSettingCreate,
    FeedbackSettingPublic,
    FeedbackSettingsPublic,
    FrameFeedback,
)
from backend.services import access
from backend.services import feedback as feedback_service

router = APIRouter(tags=["feedback"])


def _public(s: FeedbackSetting) -> FeedbackSettingPublic:
    return FeedbackSettingPublic(
        id=s.id,
        project_id=s.project_id,
        name=s.name,
        version=s.version,
        params=s.params,
        created_at=s.created_at,
    )


@router.get("/projects/{project_id}/feedback-settings", response_model=FeedbackSettingsPublic)
def list_feedback_settings(project_id: Id, db: SessionDep, user: CurrentUser) -> FeedbackSettingsPublic:
    """Every version of every setting; ``default`` version 0 (the built-in) if none saved."""
    project = access.require_project(db, user, project_id)
    rows = list(
        db.scalars(
            select(FeedbackSetting)
            .where(FeedbackSetting.project_id == project_id)
            .order_by(FeedbackSetting.name, FeedbackSetting.version)
        )
    )
    if not any(r.name == feedback_service.DEFAULT_NAME for r in rows):
        rows.insert(0, feedback_service.get_setting(db, project))
    return FeedbackSettingsPublic(items=[_public(r) for r in rows])


@router.post(
    "/projects/{project_id}/feedback-settings", response_model=FeedbackSettingPublic, status_code=201
)
def create_feedback_setting(
    project_id: Id, body: FeedbackSettingCreate, db: SessionDep, user: CurrentUser
) -> FeedbackSettingPublic:
    """Admins: save a new version of a named setting (versions are never edited)."""
    project = access.require_project(db, user, project_id, Role.admin)
    s = feedback_service.save_setting(db, project, name=body.name, params=body.params.model_dump(), user=user)
    db.commit()
    return _public(s)


@router.get("/drives/{drive_id}/feedback", response_model=DriveFeedbackPublic)
def drive_feedback(
    drive_id: Id,
    db: SessionDep,
    user: CurrentUser,
    setting: str = "default",
    version: Index | None = Query(None, description="default: the latest"),
) -> DriveFeedbackPublic:
    """Per-frame feedback of the labeled frames, with the parameters and the normalizer used.
    With scope ``dataset`` the normalizer spans all live drives of the project."""
    drive = access.require_drive(db, user, drive_id)
    project = access.require_project(db, user, drive.project_id)
    s = feedback_service.get_setting(db, project, setting, version)
    if s.params.get("scope", "dataset") == "dataset":
        from backend.models import Drive

        drives = list(
            db.scalars(
                select(Drive)
                .where(Drive.project_id == project.id, Drive.deleted_at.is_(None))
                .order_by(Drive.id)
            )
        )
    else:
        drives = [drive]
    res = feedback_service.compute(db, drives, s.params)
    df = res.drives[drive.id]
    return DriveFeedbackPublic(
        drive_id=drive_id,
        setting=s.name,
        setting_version=s.version,
        params=res.params,
        normalizer_deg=res.normalizer_deg,
        label_version=res.label_version,
        items=[
            FrameFeedback(frame=int(i), theta=float(t), c_deg=float(c), f=float(f))
            for i, t, c, f in zip(df.frames, df.theta, df.correction_deg, df.f, strict=True)
        ],
    )
