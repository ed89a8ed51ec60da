"""An evaluation's trials sent to labeling as drives of the project (worker/rollouts.py)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from sqlalchemy import func, select

from backend import queue
from backend.api.deps import CurrentUser, SessionDep
from backend.errors import ApiError
from backend.models import EvalTrial, Role
from backend.queue import RolloutsMessage
from backend.schemas.base import Id
from backend.schemas.rollouts import RolloutsCreate, RolloutsQueued
from backend.services import access

router = APIRouter(tags=["rollouts"])


@router.post("/evaluations/{evaluation_id}/rollouts", response_model=RolloutsQueued, status_code=202)
def send_to_labeling(
    evaluation_id: Id, body: RolloutsCreate, request: Request, db: SessionDep, user: CurrentUser
) -> RolloutsQueued:
    """Project admins: an eval worker drives the evaluation's first ``trials`` trials again and
    saves them as drives of the project (frames from the simulator's camera, θ the policy's
    steering, provenance in the meta), within ``max_minutes`` in all; they then appear in the
    drive list to assign. Idempotent per (evaluation, trial, round)."""
    ev = access.require_evaluation(db, user, evaluation_id, Role.admin)
    if ev.simulator != "lanefollow":
        raise ApiError(
            422,
            "validation_error",
            f"evaluation {ev.id} ran on {ev.simulator}: only the built-in simulator's trials can be driven "
            "again",
        )
    n = db.scalar(select(func.count()).select_from(EvalTrial).where(EvalTrial.evaluation_id == ev.id)) or 0
    if n == 0:
        raise ApiError(409, "conflict", f"evaluation {ev.id} has no finished trials yet")
    trials = min(body.trials, n)
    message = RolloutsMessage(
        evaluation_id=ev.id, trials=trials, max_minutes=body.max_minutes, round=body.round
    )
    queue.send(request.app.state.celery, queue.ROLLOUTS, message)
    return RolloutsQueued(evaluation_id=ev.id, trials=trials, max_minutes=body.max_minutes, round=body.round)
