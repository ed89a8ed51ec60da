"""Projects."""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict, Field, create_model

from backend.schemas.base import Input, Public
from backseat.cameras import BOUNDS, CROP_FIELDS, GEOMETRY_FIELDS, UNITS


class ProjectPublic(Public):
    id: int
    name: str
    description: str
    created_at: datetime


class ProjectsPublic(BaseModel):
    items: list[ProjectPublic]


class ProjectCreate(Input):
    name: str = Field(min_length=1, max_length=100)
    description: str = ""


def _camera_field(name: str, typ: Any) -> Any:
    lo, hi = BOUNDS[name]
    return (typ, Field(None, ge=lo, le=hi, description=UNITS[name]))


def _build_camera_update() -> type[BaseModel]:
    fields: dict[str, Any] = {
        name: _camera_field(name, int | None if name in ("width", "height") else float | None)
        for name in (*GEOMETRY_FIELDS, *CROP_FIELDS)
    }

    class _CameraUpdateBase(Input):  # a request body: JSON types as the OpenAPI states them
        model_config = ConfigDict(extra="forbid")

    model = create_model("ProjectCameraUpdate", __base__=_CameraUpdateBase, **fields)
    model.__doc__ = (
        "The fields to change (bounds from backseat.cameras.BOUNDS); the others keep the project's "
        "current value (or the built-in simulator's, for a project without a camera). An unknown "
        "field is a 422 naming it."
    )
    return model


if TYPE_CHECKING:
    ProjectCameraUpdate = BaseModel
else:
    ProjectCameraUpdate = _build_camera_update()


class ProjectCameraPublic(BaseModel):
    """A camera: frame size, geometry (backseat.sim.camera.CameraParams) and training's crop."""

    width: int = Field(description=UNITS["width"])
    height: int = Field(description=UNITS["height"])
    hfov_deg: float = Field(description=UNITS["hfov_deg"])
    height_m: float = Field(description=UNITS["height_m"])
    pitch_deg: float = Field(description=UNITS["pitch_deg"])
    forward_m: float = Field(description=UNITS["forward_m"])
    crop_top: float | None = Field(None, description=UNITS["crop_top"])
    crop_bottom: float | None = Field(None, description=UNITS["crop_bottom"])


class ProjectSettingsPublic(BaseModel):
    project_id: int
    camera: ProjectCameraPublic | None = Field(
        description="the project's camera; null: each import format's default (camera_defaults)"
    )
    camera_defaults: dict[str, ProjectCameraPublic] = Field(
        description="import format -> the camera a drive of it gets when the project has none"
    )
    drives: int = Field(
        description="live drives of the project: they keep the camera recorded at their import "
        "when the project's camera changes"
    )


class ProjectSettingsUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    camera: ProjectCameraUpdate | None = Field(
        description="fields to change; null clears the project's camera (back to each format's default)"
    )
