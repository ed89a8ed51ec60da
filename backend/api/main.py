from typing import Any

from fastapi import APIRouter
from fastapi.routing import APIRoute

from backend.api.routes import (
    assignments,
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
    model_export,
    models,
    projects,
    rollouts,
    rounds,
    synthetic,
    tokens,
    training_options,
    users,
)
from backend.schemas.errors import ErrorResponse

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

# Answers that depend on what a route takes, declared by rule (so every route documents the
# statuses it can give, and schemathesis' status-code check holds over the whole API).
_BODY_ERRORS = {
    400: "the body cannot be parsed (e.g. malformed multipart data)",
    413: "the body is over this route's size limit (BACKSEAT_MAX_BODY_BYTES, or BACKSEAT_MAX_UPLOAD_BYTES "
    "for routes that take files); checked before it is read",
}
_UNSAFE_ERRORS = {409: "conflicts with the current state (e.g. a name already taken, a finished job)"}
_ALWAYS = {503: "the database is unavailable; retry after Retry-After"}


def _declare_shared_errors(router: APIRouter) -> None:
    for route in router.routes:
        if not isinstance(route, APIRoute):
            continue
        codes = dict(_ALWAYS)
        if route.body_field is not None:
            codes |= _BODY_ERRORS
        if (route.methods or set()) & {"POST", "PUT", "PATCH", "DELETE"}:
            codes |= _UNSAFE_ERRORS
        for code, text in codes.items():
            route.responses.setdefault(code, {"model": ErrorResponse, "description": text})


api_router = APIRouter(prefix="/api", responses=_ERRORS)
for module in (
    health,
    auth,
    users,
    tokens,
    projects,
    jobs,
    training_options,
    models,
    model_export,
    evaluations,
    grids,
    members,
    drives,
    frames,
    labels,
    feedback,
    datasets,
    export,
    me_settings,
    dashboard,
    assignments,
    drive_sim,
    synthetic,
    rollouts,
    rounds,
):
    _declare_shared_errors(module.router)
    api_router.include_router(module.router)
