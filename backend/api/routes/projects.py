from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import func, select

from backend.api.deps import CurrentUser, SessionDep
from backend.errors import ApiError
from backend.models import Drive, Project, ProjectMember, Role
from backend.schemas.base import Id
from backend.schemas.errors import ErrorResponse
from backend.schemas.projects import (
    ProjectCameraPublic,
    ProjectPublic,
    ProjectSettingsPublic,
    ProjectSettingsUpdate,
    ProjectsPublic,
)
from backend.services import access
from backend.services.project_camera import project_camera
from backseat.cameras import CROP_FIELDS, FORMAT_DEFAULTS, CameraError, ProjectCamera
from backseat.sim.camera import CameraParams

router = APIRouter(prefix="/projects", tags=["projects"])


@router.get("", response_model=ProjectsPublic)
def list_projects(db: SessionDep, user: CurrentUser) -> ProjectsPublic:
    """Projects the user is a member of (all of them for admins)."""
    query = select(Project).order_by(Project.id)
    if user.role != Role.admin:
        query = query.join(ProjectMember).where(ProjectMember.user_id == user.id)
    return ProjectsPublic(items=[ProjectPublic.model_validate(p) for p in db.scalars(query).all()])


def _settings(db: SessionDep, project: Project) -> ProjectSettingsPublic:
    cam = project_camera(project)
    n = db.scalar(
        select(func.count())
        .select_from(Drive)
        .where(Drive.project_id == project.id, Drive.deleted_at.is_(None))
    )
    return ProjectSettingsPublic(
        project_id=project.id,
        camera=ProjectCameraPublic(**cam.to_dict()) if cam else None,
        camera_defaults={
            fmt: ProjectCameraPublic(**ProjectCamera(params).to_dict())
            for fmt, params in FORMAT_DEFAULTS.items()
        },
        drives=int(n or 0),
    )


@router.get("/{project_id}/settings", response_model=ProjectSettingsPublic)
def get_project_settings(project_id: Id, db: SessionDep, user: CurrentUser) -> ProjectSettingsPublic:
    """Admins: the project's settings: its camera (frame size, geometry, crop) that imports
    are checked against and training crops by, and each format's default camera."""
    project = access.require_project(db, user, project_id, Role.admin)
    return _settings(db, project)


@router.patch(
    "/{project_id}/settings",
    response_model=ProjectSettingsPublic,
    responses={
        422: {"model": ErrorResponse, "description": "an unknown camera field or a value out of range"}
    },
)
def update_project_settings(
    project_id: Id, body: ProjectSettingsUpdate, db: SessionDep, user: CurrentUser
) -> ProjectSettingsPublic:
    """Admins: change the project's camera (the fields given; the others kept), or clear it
    with ``{"camera": null}``. Allowed when the project has drives: those keep the camera
    recorded in their metadata at import; later imports are checked against the new one."""
    project = access.require_project(db, user, project_id, Role.admin)
    if "camera" in body.model_fields_set:
        if body.camera is None:
            project.camera = None
        else:
            current = project_camera(project)
            base = current.to_dict() if current else ProjectCamera(CameraParams()).to_dict()
            given = body.camera.model_dump(exclude_unset=True)
            # A geometry field cannot be empty: null keeps it (as the OpenAPI's nullable says);
            # a crop field's null is a value (no crop on that side).
            doc = {**base, **{k: v for k, v in given.items() if v is not None or k in CROP_FIELDS}}
            try:
                project.camera = ProjectCamera.from_dict(doc).to_dict()
            except CameraError as e:
                field = f"body.camera.{e.field}"
                raise ApiError(
                    422, "validation_error", f"{field}: {e}", details=[{"field": field, "message": str(e)}]
                ) from None
        db.commit()
    return _settings(db, project)
