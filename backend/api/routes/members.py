"""Projects' membership: admins create projects and manage who is in them, with which role."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from backend.api.deps import AdminUser, CurrentUser, SessionDep
from backend.errors import ApiError, not_found
from backend.models import Project, ProjectMember, Role, User
from backend.schemas.base import Id
from backend.schemas.members import MemberPublic, MembersPublic, MemberUpsert
from backend.schemas.projects import ProjectCreate, ProjectPublic
from backend.services import access

router = APIRouter(tags=["members"])


@router.post("/projects", response_model=ProjectPublic, status_code=201)
def create_project(body: ProjectCreate, db: SessionDep, user: AdminUser) -> ProjectPublic:
    """Admins: a new project."""
    p = Project(name=body.name, description=body.description)
    try:
        with db.begin_nested():
            db.add(p)
            db.flush()
    except IntegrityError:
        raise ApiError(409, "conflict", f"a project named {body.name!r} exists") from None
    db.commit()
    return ProjectPublic.model_validate(p)


@router.get("/projects/{project_id}/members", response_model=MembersPublic)
def list_members(project_id: Id, db: SessionDep, user: CurrentUser) -> MembersPublic:
    access.require_project(db, user, project_id)
    rows = db.execute(
        select(ProjectMember, User.username)
        .join(User)
        .where(ProjectMember.project_id == project_id)
        .order_by(User.id)
    ).all()
    return MembersPublic(items=[MemberPublic(user_id=m.user_id, username=n, role=m.role) for m, n in rows])


@router.put("/projects/{project_id}/members", response_model=MemberPublic)
def upsert_member(project_id: Id, body: MemberUpsert, db: SessionDep, user: CurrentUser) -> MemberPublic:
    """Project admins: add a user or change their role in the project."""
    access.require_project(db, user, project_id, Role.admin)
    target = db.get(User, body.user_id)
    if target is None:
        raise not_found(f"user {body.user_id}")
    m = db.get(ProjectMember, (project_id, body.user_id))
    if m is None:
        m = ProjectMember(project_id=project_id, user_id=body.user_id, role=body.role)
        db.add(m)
    else:
        m.role = body.role
    db.commit()
    return MemberPublic(user_id=target.id, username=target.username, role=body.role)


@router.delete("/projects/{project_id}/members/{user_id}", status_code=204)
def remove_member(project_id: Id, user_id: Id, db: SessionDep, user: CurrentUser) -> None:
    access.require_project(db, user, project_id, Role.admin)
    m = db.get(ProjectMember, (project_id, user_id))
    if m is None:
        raise not_found(f"member {user_id} of project {project_id}")
    db.delete(m)
    db.commit()
