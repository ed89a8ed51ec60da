"""Drives and their import."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, computed_field

from backend.schemas.base import Public
from backend.schemas.errors import ErrorDetail
from backend.services.rounds import drive_round


class DrivePublic(Public):
    id: int
    project_id: int
    name: str
    theta_max_deg: float
    fps: float
    n_frames: int
    duration_s: float
    has_images: bool
    source_format: str
    created_at: datetime
    deleted_at: datetime | None
    meta: dict[str, Any] = {}

    @computed_field(description="0: demonstrations and imports; k: rollouts of a model of round k")
    def round(self) -> int:
        return drive_round(self.meta)


class DrivesPublic(BaseModel):
    items: list[DrivePublic]


class DriveImportProgress(BaseModel):
    """One line of the NDJSON stream of POST .../drives?stream=true."""

    # every line carries every field (null where unused): say so in the schema clients generate from
    model_config = ConfigDict(json_schema_serialization_defaults_required=True)

    stage: str = Field(
        description="unpack | telemetry | frames | chunks | upload | rows | labels | done | error. "
        "Each long stage reports at its start (done 0), every few percent or ~0.25 s, and at its end"
    )
    done: int = Field(0, description="items of the stage done so far (members, rows, frames, files)")
    total: int = Field(0, description="items of the stage; 0 when not known yet")
    drive: DrivePublic | None = None
    error: ErrorDetail | None = None


class DeleteResult(BaseModel):
    drive_id: int
    deleted: Literal["soft", "hard"] = Field(description="soft: has labels, restorable by an admin")
