"""A project's camera as the core reads it (:class:`backseat.cameras.ProjectCamera`), from
the row's ``camera`` column; the API validates before it stores, so a stored camera reads."""

from __future__ import annotations

from backend.models import Project
from backseat.cameras import ProjectCamera


def project_camera(project: Project | None) -> ProjectCamera | None:
    """The project's camera, or None when it has not set one (each format's default)."""
    if project is None or not project.camera:
        return None
    return ProjectCamera.from_dict(project.camera)
