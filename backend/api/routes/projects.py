from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import select

from backend.api.deps import CurrentUser, SessionDep
from backend.models import Project, ProjectMember, Role
from backend.schemas.projects import ProjectPublic, ProjectsPublic

router = APIRouter(prefix="/projects", tags=["projects"])


@router.get("", response_model=ProjectsPublic)
def list_projects(db: SessionDep, user: CurrentUser) -> ProjectsPublic:
    """Projects the user is a member of (all of them for admins)."""
    query = select(Project).order_by(Project.id)
    if user.role != Role.admin:
        query = query.join(ProjectMember).where(ProjectMember.user_id == user.id)
    return ProjectsPublic(items=[ProjectPublic.model_validate(p) for p in db.scalars(query).all()])
