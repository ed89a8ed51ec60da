"""Experiment grids: one request queues losses x alpha x lr x seeds training jobs, each
evaluated when it succeeds; the grid's results are grouped per cell."""

from __future__ import annotations

from fastapi import APIRouter, Request
from sqlalchemy import select

from backend.api.deps import AnnotatorUser, CurrentUser, SessionDep
from backend.api.routes.jobs import job_public, queue_committed
from backend.models import TERMINAL_JOB_STATUSES, Grid, Job, Role
from backend.schemas.base import Id
from backend.schemas.grids import GridCreate, GridGroup, GridPublic, GridsPublic
from backend.services import access
from backend.services import jobs as service

router = APIRouter(prefix="/grids", tags=["grids"])


def grid_public(db: SessionDep, grid: Grid, *, details: bool = True) -> GridPublic:
    out = GridPublic.model_validate(grid)
    if details:
        jobs = db.scalars(select(Job).where(Job.grid_id == grid.id).order_by(Job.id)).all()
        out.jobs = [job_public(j) for j in jobs]
        out.groups = [GridGroup.model_validate(g) for g in service.grid_groups(db, grid)]
    return out


@router.post("", response_model=GridPublic, status_code=201)
def create_grid(body: GridCreate, request: Request, db: SessionDep, user: AnnotatorUser) -> GridPublic:
    """Needs the annotator role in the base snapshot's project; the grid belongs to it."""
    access.require_snapshot_for(
        db, user, body.base.snapshot_id, field="base.snapshot_id", minimum=Role.annotator
    )
    grid, jobs = service.create_grid(
        db,
        base=body.base,
        axes=body.axes.model_dump(mode="json"),
        evaluate=body.evaluate,
        preset=body.preset,
        name=body.name,
        max_jobs=body.max_jobs,
        user_id=user.id,
        max_attempts=request.app.state.settings.job_max_attempts,
    )
    queue_committed(request, db, jobs)
    return grid_public(db, grid)


@router.get("", response_model=GridsPublic)
def list_grids(db: SessionDep, user: CurrentUser, project_id: Id | None = None) -> GridsPublic:
    """The grids of the projects you are a member of (or of ``project_id``), newest first."""
    scope = access.project_scope(db, user, Grid.project_id, project_id)
    grids = db.scalars(select(Grid).where(*scope).order_by(Grid.id.desc())).all()
    return GridsPublic(items=[grid_public(db, g, details=False) for g in grids])


@router.get("/{grid_id}", response_model=GridPublic)
def read_grid(grid_id: Id, db: SessionDep, user: CurrentUser) -> GridPublic:
    """Jobs and results grouped by the varying axes (seeds pooled): per track, the spread of
    the models' mean time lasted and of all trials."""
    grid = access.require_grid(db, user, grid_id)
    return grid_public(db, grid)


@router.post("/{grid_id}/cancel", response_model=GridPublic)
def cancel_grid(grid_id: Id, request: Request, db: SessionDep, user: AnnotatorUser) -> GridPublic:
    """Cancel every unfinished job of the grid (its evaluations included). Needs the
    annotator role in the grid's project."""
    grid = access.require_grid(db, user, grid_id, Role.annotator)
    for job in db.scalars(select(Job).where(Job.grid_id == grid_id).with_for_update()).all():
        if job.status not in TERMINAL_JOB_STATUSES:
            service.cancel_job(db, job, sender=request.app.state.celery)
    db.commit()
    return grid_public(db, grid)
