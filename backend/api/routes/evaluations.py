"""Evaluation results: summary, per-trial rows and trial videos (.webm, Range requests)."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, Response
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.deps import CurrentUser, SessionDep
from backend.errors import not_found
from backend.models import EvalTrial, Evaluation, Job, JobStatus
from backend.schemas.base import Id, Index
from backend.schemas.evaluations import EvalTrialPublic, EvaluationPublic
from backend.services import access
from backend.storage import Storage

router = APIRouter(prefix="/evaluations", tags=["evaluations"])


def evaluation_public(db: Session, ev: Evaluation, *, trials: bool = True) -> EvaluationPublic:
    out = EvaluationPublic.model_validate(ev, from_attributes=True)
    job = db.get(Job, ev.job_id) if ev.job_id else None
    out.status = job.status.value if job is not None else "succeeded"
    out.trials_done = len(ev.trial_rows)
    if job is not None:
        out.progress, out.message = job.progress or 0.0, job.message or ""
        out.eta_s = job.eta_s if job.status == JobStatus.running else None
        if job.status != JobStatus.succeeded:
            out.trials_done = min(job.step or 0, ev.trials)
    out.trial_rows = []
    if trials:
        for t in ev.trial_rows:
            row = EvalTrialPublic.model_validate(t)
            if t.video_key:
                row.video_url = f"/api/evaluations/{ev.id}/trials/{t.trial}/video"
            out.trial_rows.append(row)
    return out


@router.get("/{evaluation_id}", response_model=EvaluationPublic)
def read_evaluation(evaluation_id: Id, db: SessionDep, user: CurrentUser) -> EvaluationPublic:
    return evaluation_public(db, access.require_evaluation(db, user, evaluation_id))


@router.get("/{evaluation_id}/trials/{trial}/video", response_class=Response)
def trial_video(
    evaluation_id: Id, trial: Index, request: Request, db: SessionDep, user: CurrentUser
) -> Response:
    """The trial's VP8 WebM (seekable: local storage answers Range requests)."""
    access.require_evaluation(db, user, evaluation_id)
    row = db.scalar(
        select(EvalTrial).where(EvalTrial.evaluation_id == evaluation_id, EvalTrial.trial == trial)
    )
    if row is None or not row.video_key:
        raise not_found(f"video of trial {trial} of evaluation {evaluation_id}")
    storage = Storage.from_settings(request.app.state.settings)
    if storage.is_local():
        return FileResponse(Path(storage.path(row.video_key)), media_type="video/webm")
    return Response(storage.read_bytes(row.video_key), media_type="video/webm")
