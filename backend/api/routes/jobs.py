"""Training and evaluation jobs: create (validated config), read, list, metrics, cancel."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.deps import AnnotatorUser, CurrentUser, SessionDep
from backend.errors import ApiError
from backend.models import Job, JobKind, JobMetric, JobStatus, Role
from backend.schemas.base import INT64_MAX, Id
from backend.schemas.jobs import JobCreate, JobMetricPublic, JobMetricsPublic, JobPublic, JobsPublic
from backend.services import access
from backend.services import jobs as service

router = APIRouter(prefix="/jobs", tags=["jobs"])


def job_public(job: Job) -> JobPublic:
    out = JobPublic.model_validate(job)
    if job.kind == JobKind.train:
        mid = (job.result or {}).get("model_id")
        out.model_id = int(mid) if mid is not None else None
    else:
        out.model_id = job.config.get("model_id")
        out.evaluation_id = job.config.get("evaluation_id")
    return out


def queue_committed(request: Request, db: Session, jobs: list[Job]) -> None:
    """Commit the rows, then send their messages (a worker re-reads the row it is given)."""
    db.commit()
    try:
        service.dispatch(request.app.state.celery, jobs)
    except Exception as exc:  # noqa: BLE001 (broker down: say so, and do not leave them queued)
        for job in jobs:
            job.status = JobStatus.failed
            job.error = f"could not queue: {type(exc).__name__}: {exc}"
        db.commit()
        raise ApiError(
            503, "broker_unavailable", f"the job queue is unavailable ({type(exc).__name__}); retry shortly"
        ) from exc


@router.post("", response_model=JobPublic, status_code=201)
def create_job(body: JobCreate, request: Request, db: SessionDep, user: AnnotatorUser) -> JobPublic:
    """Queue a training job; the evaluations in ``evaluate`` are queued when it succeeds.
    Needs the annotator role in the snapshot's project; the job belongs to that project."""
    access.require_snapshot_for(
        db, user, body.config.snapshot_id, field="config.snapshot_id", minimum=Role.annotator
    )
    config = service.apply_preset(body.config, body.preset)
    specs = [service.apply_eval_preset(s, body.preset) for s in body.evaluate]
    job = service.create_train_job(
        db,
        config=config,
        evaluate=specs,
        name=body.name,
        user_id=user.id,
        max_attempts=request.app.state.settings.job_max_attempts,
    )
    queue_committed(request, db, [job])
    return job_public(job)


@router.get("", response_model=JobsPublic)
def list_jobs(
    db: SessionDep,
    user: CurrentUser,
    status: JobStatus | None = None,
    kind: JobKind | None = None,
    grid_id: Id | None = None,
    project_id: Id | None = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 100,
    offset: Annotated[int, Query(ge=0, le=INT64_MAX)] = 0,
) -> JobsPublic:
    """Newest first; the jobs of the projects you are a member of (or of ``project_id``)."""
    filters = access.project_scope(db, user, Job.project_id, project_id)
    if status is not None:
        filters.append(Job.status == status)
    if kind is not None:
        filters.append(Job.kind == kind)
    if grid_id is not None:
        filters.append(Job.grid_id == grid_id)
    rows = db.scalars(select(Job).where(*filters).order_by(Job.id.desc()).limit(limit).offset(offset)).all()
    return JobsPublic(items=[job_public(j) for j in rows], total=service.count_jobs(db, *filters))


@router.get("/{job_id}", response_model=JobPublic)
def read_job(job_id: Id, db: SessionDep, user: CurrentUser) -> JobPublic:
    return job_public(access.require_job(db, user, job_id))


@router.get("/{job_id}/metrics", response_model=JobMetricsPublic)
def read_job_metrics(
    job_id: Id,
    db: SessionDep,
    user: CurrentUser,
    kind: Literal["step", "epoch"] | None = None,
    after_id: Annotated[
        int, Query(ge=0, le=INT64_MAX, description="only rows after this id (for polling)")
    ] = 0,
    limit: Annotated[int, Query(ge=1, le=10000)] = 5000,
) -> JobMetricsPublic:
    """The job's metric history: throttled step rows and one row per epoch end."""
    access.require_job(db, user, job_id)
    q = select(JobMetric).where(JobMetric.job_id == job_id, JobMetric.id > after_id)
    if kind is not None:
        q = q.where(JobMetric.kind == kind)
    rows = db.scalars(q.order_by(JobMetric.id).limit(limit)).all()
    return JobMetricsPublic(items=[JobMetricPublic.model_validate(r) for r in rows])


@router.post("/{job_id}/cancel", response_model=JobPublic)
def cancel_job(job_id: Id, request: Request, db: SessionDep, user: AnnotatorUser) -> JobPublic:
    """A queued job is cancelled at once; a running one stops at its next step check
    (within a heartbeat) and ends as cancelled. 409 if it has already finished.
    Needs the annotator role in the job's project."""
    job = access.require_job(db, user, job_id, Role.annotator, for_update=True)
    service.cancel_job(db, job, sender=request.app.state.celery)
    db.commit()
    return job_public(job)
