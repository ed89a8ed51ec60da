"""Who may do what in which project. Global admins may do everything; everyone else acts
with their role *in the project* (ProjectMember.role), capped by their account role.
Another project's data answers 404, so ids do not leak what exists."""

from __future__ import annotations

from typing import Any

from sqlalchemy import ColumnElement, select
from sqlalchemy.orm import Session

from backend.domain_errors import Forbidden, NotFound
from backend.models import (
    DatasetSnapshot,
    Drive,
    DriveAssignment,
    Evaluation,
    Grid,
    Job,
    LabelingPass,
    Project,
    ProjectMember,
    Role,
    TrainedModel,
    User,
)

RANK = {Role.viewer: 0, Role.annotator: 1, Role.admin: 2}


def project_role(db: Session, user: User, project_id: int) -> Role | None:
    if user.role == Role.admin:
        return Role.admin
    member = db.get(ProjectMember, (project_id, user.id))
    if member is None:
        return None
    return min(member.role, user.role, key=lambda r: RANK[r])


def require_project(db: Session, user: User, project_id: int, minimum: Role = Role.viewer) -> Project:
    project = db.get(Project, project_id)
    role = project_role(db, user, project_id) if project is not None else None
    if project is None or role is None:
        raise NotFound(f"project {project_id} not found")
    if RANK[role] < RANK[minimum]:
        raise Forbidden(
            f"needs the {minimum.value} role in project {project.name!r} (you are {role.value})",
        )
    return project


def require_drive(
    db: Session, user: User, drive_id: int, minimum: Role = Role.viewer, *, include_deleted: bool = False
) -> Drive:
    drive = db.get(Drive, drive_id)
    if drive is None or project_role(db, user, drive.project_id) is None:
        raise NotFound(f"drive {drive_id} not found")
    if drive.deleted_at is not None and (not include_deleted or drive.meta.get("importing")):
        raise NotFound(f"drive {drive_id} not found")  # an importing drive is hidden like a deleted one
    require_project(db, user, drive.project_id, minimum)
    return drive


def can_label(db: Session, user: User, drive: Drive) -> bool:
    """Annotators label the drives assigned to them; admins any drive of their project."""
    role = project_role(db, user, drive.project_id)
    if role == Role.admin:
        return True
    if role != Role.annotator:
        return False
    return db.get(DriveAssignment, (drive.id, user.id)) is not None


def require_labeler(db: Session, user: User, drive_id: int) -> Drive:
    drive = require_drive(db, user, drive_id)
    if not can_label(db, user, drive):
        raise Forbidden(f"drive {drive_id} is not assigned to you for labeling")
    return drive


def require_pass(db: Session, user: User, pass_id: int, *, own: bool = True) -> tuple[LabelingPass, Drive]:
    lp = db.get(LabelingPass, pass_id)
    if lp is None:
        raise NotFound(f"labeling pass {pass_id} not found")
    drive = db.get(Drive, lp.drive_id)
    if drive is None or project_role(db, user, drive.project_id) is None or drive.deleted_at is not None:
        raise NotFound(f"labeling pass {pass_id} not found")
    if own and lp.user_id != user.id:
        raise Forbidden(f"labeling pass {pass_id} belongs to another annotator")
    return lp, drive


def require_snapshot(db: Session, user: User, snapshot_id: int) -> DatasetSnapshot:
    snap = db.get(DatasetSnapshot, snapshot_id)
    # one being built is not there yet (datasets.create_snapshot_in_steps)
    if snap is None or project_role(db, user, snap.project_id) is None or snap.status == "building":
        raise NotFound(f"dataset {snapshot_id} not found")
    return snap


def visible_project_ids(db: Session, user: User) -> list[int]:
    if user.role == Role.admin:
        return list(db.scalars(select(Project.id)))
    return list(db.scalars(select(ProjectMember.project_id).where(ProjectMember.user_id == user.id)))


def project_scope(
    db: Session, user: User, column: Any, project_id: int | None = None
) -> list[ColumnElement[bool]]:
    """WHERE clauses keeping a list to the projects the user is a member of (admins: all),
    or to ``project_id`` alone (404 if the user cannot see it). ``column``: a project_id."""
    if project_id is not None:
        require_project(db, user, project_id)
        return [column == project_id]
    if user.role == Role.admin:
        return []
    return [column.in_(select(ProjectMember.project_id).where(ProjectMember.user_id == user.id))]


def _in_project(db: Session, user: User, project_id: int, minimum: Role, what: str) -> None:
    """404 (``what`` not found) unless a member; 403 if the role there is below ``minimum``."""
    if project_role(db, user, project_id) is None:
        raise NotFound(f"{what} not found")
    require_project(db, user, project_id, minimum)


def require_snapshot_for(
    db: Session, user: User, snapshot_id: int, *, field: str, minimum: Role
) -> DatasetSnapshot:
    """The snapshot a job or grid is created on, named by a request field: 404 naming the
    field when it does not exist or is another project's; 403 below ``minimum`` there."""
    snap = db.get(DatasetSnapshot, snapshot_id)
    if snap is None or project_role(db, user, snap.project_id) is None:
        msg = f"dataset snapshot {snapshot_id} not found"
        raise NotFound(msg, field=field)
    require_project(db, user, snap.project_id, minimum)
    return snap


def require_job(
    db: Session, user: User, job_id: int, minimum: Role = Role.viewer, *, for_update: bool = False
) -> Job:
    job = db.get(Job, job_id, with_for_update=for_update)
    if job is None:
        raise NotFound(f"job {job_id} not found")
    _in_project(db, user, job.project_id, minimum, f"job {job_id}")
    return job


def require_grid(db: Session, user: User, grid_id: int, minimum: Role = Role.viewer) -> Grid:
    grid = db.get(Grid, grid_id)
    if grid is None:
        raise NotFound(f"grid {grid_id} not found")
    _in_project(db, user, grid.project_id, minimum, f"grid {grid_id}")
    return grid


def require_model(db: Session, user: User, model_id: int, minimum: Role = Role.viewer) -> TrainedModel:
    model = db.get(TrainedModel, model_id)
    if model is None:
        raise NotFound(f"model {model_id} not found")
    _in_project(db, user, model.project_id, minimum, f"model {model_id}")
    return model


def require_evaluation(
    db: Session, user: User, evaluation_id: int, minimum: Role = Role.viewer
) -> Evaluation:
    ev = db.get(Evaluation, evaluation_id)
    if ev is None:
        raise NotFound(f"evaluation {evaluation_id} not found")
    _in_project(db, user, ev.project_id, minimum, f"evaluation {evaluation_id}")
    return ev
