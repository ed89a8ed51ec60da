from typing import Any

from fastapi import APIRouter

from backend.api.routes import (
    auth,
    dashboard,
    datasets,
    drive_sim,
    drives,
    evaluations,
    export,
    feedback,
    frames,
    grids,
    health,
    jobs,
    labels,
    me_settings,
    members,
    models,
    projects,
    rollouts,
    synthetic,
    tokens,
    users,
)
from backend.schemas import ErrorResponse

ISSUE5_ROUTERS = (members, drives, frames, labels, feedback, datasets, export)

# Every route documents the shared error body, so the generated client types it.
_ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorResponse, "description": text}
    for code, text in [
        (401, "not logged in"),
        (403, "forbidden or CSRF failure"),
        (404, "not found"),
        (422, "invalid input; details name each field"),
    ]
}

api_router = APIRouter(prefix="/api", responses=_ERRORS)
for module in (
    health,
    auth,
    users,
    tokens,
    projects,
    jobs,
    models,
    evaluations,
    grids,
    *ISSUE5_ROUTERS,
    me_settings,
    dashboard,
    drive_sim,
    synthetic,
    rollouts,
):
    api_router.include_router(module.router)
