"""First-run set-up shared by ``make run`` and tests: migrations, the admin account,
and the demo project."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.core.security import generate_password
from backend.models import Project, ProjectMember, Role, User
from backend.services import users

DEMO_PROJECT = "Demo"


def ensure_admin(db: Session, *, username: str = "admin") -> str | None:
    """Create the admin account if there is none; returns its generated password the
    first time only (None when an admin already exists)."""
    if db.scalar(select(User).where(User.role == Role.admin)) is not None:
        return None
    password = generate_password()
    users.create_user(db, username=username, password=password, role=Role.admin)
    return password


def seed_demo(db: Session) -> Project:
    """A demo project every user belongs to. Idempotent."""
    project = db.scalar(select(Project).where(Project.name == DEMO_PROJECT))
    if project is None:
        project = Project(name=DEMO_PROJECT, description="Simulated drives to try labeling on.")
        db.add(project)
        db.flush()
    member_ids = set(db.scalars(select(ProjectMember.user_id).where(ProjectMember.project_id == project.id)))
    for user in db.scalars(select(User)):
        if user.id not in member_ids:
            db.add(ProjectMember(project_id=project.id, user_id=user.id, role=user.role))
    return project
