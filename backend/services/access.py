"""Who may do what in which project. Global admins may do everything; everyone else acts
with their role *in the project* (ProjectMember.role), capped by their account role.
Another project's data answers 404, so ids do not leak what exists."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.errors import ApiError, not_found
from backend.models import (
    DatasetSnapshot,
    Drive,
    DriveAssignment,
    LabelingPass,
    Project,
    ProjectMember,
    Role,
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
        raise not_found(f"project {project_id}")
    if RANK[role] < RANK[minimum]:
        raise ApiError(
            403,
            "forbidden",
            f"needs the {minimum.value} role in project {project.name!r} (you are {role.value})",
        )
    return project


def require_drive(
    db: Session, user: User, drive_id: int, minimum: Role = Role.viewer, *, include_deleted: bool = False
) -> Drive:
    drive = db.get(Drive, drive_id)
    if drive is None or project_role(db, user, drive.project_id) is None:
        raise not_found(f"drive {drive_id}")
    if drive.deleted_at is not None and not include_deleted:
        raise not_found(f"drive {drive_id}")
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
        raise ApiError(403, "forbidden", f"drive {drive_id} is not assigned to you for labeling")
    return drive


def require_pass(db: Session, user: User, pass_id: int, *, own: bool = True) -> tuple[LabelingPass, Drive]:
    lp = db.get(LabelingPass, pass_id)
    if lp is None:
        raise not_found(f"labeling pass {pass_id}")
    drive = db.get(Drive, lp.drive_id)
    if drive is None or project_role(db, user, drive.project_id) is None or drive.deleted_at is not None:
        raise not_found(f"labeling pass {pass_id}")
    if own and lp.user_id != user.id:
        raise ApiError(403, "forbidden", f"labeling pass {pass_id} belongs to another annotator")
    return lp, drive


def require_snapshot(db: Session, user: User, snapshot_id: int) -> DatasetSnapshot:
    snap = db.get(DatasetSnapshot, snapshot_id)
    if snap is None or project_role(db, user, snap.project_id) is None:
        raise not_found(f"dataset {snapshot_id}")
    return snap


def visible_project_ids(db: Session, user: User) -> list[int]:
    if user.role == Role.admin:
        return list(db.scalars(select(Project.id)))
    return list(db.scalars(select(ProjectMember.project_id).where(ProjectMember.user_id == user.id)))
