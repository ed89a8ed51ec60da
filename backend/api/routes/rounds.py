"""Rounds of on-policy labeling: start the next one, follow them, compare them with behavioral
cloning on the same labeled minutes (backend/services/round_chain.py, worker/rounds.py); a
live round's drive-along tasks (backend/services/drive_along_tasks.py)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from backend.api.deps import CurrentUser, SessionDep
from backend.api.routes.drives import storage_of
from backend.api.routes.jobs import queue_committed
from backend.errors import not_found
from backend.models import Role, Round
from backend.schemas.base import Id
from backend.schemas.rounds import (
    DriveAlongTaskPublic,
    DriveAlongTasksPublic,
    RoundCreate,
    RoundModel,
    RoundPublic,
    RoundsPublic,
)
from backend.services import access, car_rounds, drive_along_tasks
from backend.services import round_chain as service

router = APIRouter(tags=["rounds"])


def round_public(db: Any, row: Round) -> RoundPublic:
    def model(job_id: Id | None) -> RoundModel | None:
        r = service.model_result(db, job_id)
        return RoundModel.model_validate(r, from_attributes=True) if r is not None else None

    return RoundPublic(
        id=row.id,
        project_id=row.project_id,
        number=row.number,
        status=row.status.value,
        step=row.step,
        message=row.message,
        spec=row.spec,
        snapshot_id=row.snapshot_id,
        labeled_minutes=service.labeled_minutes(db, row.snapshot_id),
        model=model(row.train_job_id),
        bc=model(row.bc_job_id),
        drive_ids=list(row.drive_ids or []),
        **car_rounds.round_interventions(db, row),
        tasks=[task_public(db, t) for t in drive_along_tasks.round_tasks(db, row.id)],
        created_at=row.created_at,
        finished_at=row.finished_at,
    )


def task_public(db: Any, task: Any) -> DriveAlongTaskPublic:
    return DriveAlongTaskPublic.model_validate(drive_along_tasks.task_view(db, task))


@router.get("/projects/{project_id}/rounds", response_model=RoundsPublic)
def list_rounds(project_id: Id, db: SessionDep, user: CurrentUser) -> RoundsPublic:
    """Every round of the project, first to last, with its model's and BC's time lasted."""
    project = access.require_project(db, user, project_id)
    return RoundsPublic(items=[round_public(db, r) for r in service.project_rounds(db, project)])


@router.post("/projects/{project_id}/rounds", response_model=RoundPublic, status_code=201)
def start_round(
    project_id: Id, body: RoundCreate, request: Request, db: SessionDep, user: CurrentUser
) -> RoundPublic:
    """Project admins: start the next round — snapshot of the chosen earlier rounds, train with
    the preset (and BC on the same snapshot), evaluate, drive the model on training tracks and
    queue those drives for labeling (synthetic labeler or the chosen annotators). 409 while
    another round of the project is running."""
    project = access.require_project(db, user, project_id, Role.admin)
    row, jobs = service.start_round(
        db,
        storage_of(request),
        project=project,
        user=user,
        spec=body,
        max_attempts=request.app.state.settings.job_max_attempts,
    )
    queue_committed(request, db, jobs)
    return round_public(db, row)


def _round(db: Any, user: Any, round_id: Id, minimum: Role = Role.viewer) -> Round:
    row = db.get(Round, round_id)
    if row is None or access.project_role(db, user, row.project_id) is None:
        raise not_found(f"round {round_id}")
    access.require_project(db, user, row.project_id, minimum)
    return row


@router.get("/rounds/{round_id}", response_model=RoundPublic)
def get_round(round_id: Id, db: SessionDep, user: CurrentUser) -> RoundPublic:
    return round_public(db, _round(db, user, round_id))


@router.post("/rounds/{round_id}/cancel", response_model=RoundPublic)
def cancel_round(round_id: Id, db: SessionDep, user: CurrentUser) -> RoundPublic:
    """Project admins: cancel its unfinished jobs and stop the chain (409 if it has ended)."""
    row = service.cancel_round(db, _round(db, user, round_id, Role.admin))
    db.commit()
    return round_public(db, row)


@router.get("/me/drive-along-tasks", response_model=DriveAlongTasksPublic)
def my_drive_along_tasks(db: SessionDep, user: CurrentUser) -> DriveAlongTasksPublic:
    """The caller's drive-along tasks (live rounds), open ones first: each opens the Drive
    page preset with its model, track and seed (``url``)."""
    return DriveAlongTasksPublic(items=[task_public(db, t) for t in drive_along_tasks.user_tasks(db, user)])


@router.get("/drive-along-tasks/{task_id}", response_model=DriveAlongTaskPublic)
def get_drive_along_task(task_id: Id, db: SessionDep, user: CurrentUser) -> DriveAlongTaskPublic:
    """One drive-along task (members of its project): what the Drive page shows while it
    drives for it, and how long it may still record (``remaining_s``)."""
    return task_public(db, drive_along_tasks.get_task(db, user, task_id))
