"""An evaluation's trials sent to labeling as drives (backend/api/routes/rollouts.py)."""

from __future__ import annotations

from pydantic import BaseModel, Field

from backend.schemas.base import Index, Input


class RolloutsCreate(Input):
    trials: int = Field(2, ge=1, le=64, description="the evaluation's first this many trials")
    max_minutes: float = Field(5.0, gt=0, le=120, description="drive time of all of them together, at most")
    round: Index = Field(1, description="the round these rollouts belong to (round 0: demonstrations)")


class RolloutsQueued(BaseModel):
    evaluation_id: int
    trials: int
    max_minutes: float
    round: int
