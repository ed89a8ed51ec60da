"""Trained models: list, details with their evaluations, artifact download, evaluate."""

from __future__ import annotations

import io
import posixpath
import zipfile

from fastapi import APIRouter, Request
from fastapi.responses import Response
from sqlalchemy import select

from backend.api.deps import AnnotatorUser, CurrentUser, SessionDep
from backend.api.routes.evaluations import evaluation_public
from backend.api.routes.jobs import queue_committed
from backend.errors import not_found
from backend.models import DatasetSnapshot, Evaluation, Role, TrainedModel
from backend.schemas.base import Id
from backend.schemas.evaluations import EvaluationCreate, EvaluationPublic, EvaluationsPublic
from backend.schemas.jobs import EvalSpec
from backend.schemas.models import ModelPublic, ModelsPublic
from backend.services import access, recorded_evaluations
from backend.services import jobs as service
from backend.storage import Storage

router = APIRouter(prefix="/models", tags=["models"])


@router.get("", response_model=ModelsPublic)
def list_models(
    db: SessionDep, user: CurrentUser, grid_id: Id | None = None, project_id: Id | None = None
) -> ModelsPublic:
    """The models of the projects you are a member of (or of ``project_id``), newest first."""
    scope = access.project_scope(db, user, TrainedModel.project_id, project_id)
    q = select(TrainedModel).where(*scope).order_by(TrainedModel.id.desc())
    if grid_id is not None:
        q = q.where(TrainedModel.grid_id == grid_id)
    return ModelsPublic(items=[ModelPublic.model_validate(m) for m in db.scalars(q).all()])


@router.get("/{model_id}", response_model=ModelPublic)
def read_model(model_id: Id, db: SessionDep, user: CurrentUser) -> ModelPublic:
    """The model with its config, metrics history and every evaluation (per track)."""
    model = access.require_model(db, user, model_id)
    out = ModelPublic.model_validate(model)
    evs = db.scalars(select(Evaluation).where(Evaluation.model_id == model.id).order_by(Evaluation.id)).all()
    out.evaluations = [evaluation_public(db, e, trials=False) for e in evs]
    return out


@router.get("/{model_id}/artifact", response_class=Response)
def download_model(model_id: Id, request: Request, db: SessionDep, user: CurrentUser) -> Response:
    """A zip of the exported model (model.pt + config.json) for ``backseat.policy.load_policy``."""
    model = access.require_model(db, user, model_id)
    storage = Storage.from_settings(request.app.state.settings)
    base = storage.path(model.artifact_key).rstrip("/")
    files = sorted(storage.fs.find(base))
    if not files:
        raise not_found(f"artifact of model {model_id} ({model.artifact_key})")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for f in files:
            rel = posixpath.relpath(f, base)
            zf.writestr(f"model-{model_id}/{rel}", storage.read_bytes(f"{model.artifact_key}/{rel}"))
    return Response(
        buf.getvalue(),
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="model-{model_id}.zip"'},
    )


@router.get("/{model_id}/evaluations", response_model=EvaluationsPublic)
def list_model_evaluations(model_id: Id, db: SessionDep, user: CurrentUser) -> EvaluationsPublic:
    access.require_model(db, user, model_id)
    evs = db.scalars(select(Evaluation).where(Evaluation.model_id == model_id).order_by(Evaluation.id)).all()
    return EvaluationsPublic(items=[evaluation_public(db, e) for e in evs])


@router.post("/{model_id}/evaluations", response_model=EvaluationPublic, status_code=201)
def evaluate_model(
    model_id: Id, body: EvaluationCreate, request: Request, db: SessionDep, user: AnnotatorUser
) -> EvaluationPublic:
    """Queue an evaluation of the model on a simulator and track (N trials, default 8), or on a
    snapshot's recorded drives (``offline``, ``replay``). ``auto`` queues every evaluation that
    fits the model's training data and answers with the first. Needs the annotator role in the
    model's project."""
    model = access.require_model(db, user, model_id, Role.annotator)
    spec = service.apply_eval_preset(
        EvalSpec.model_validate(body.model_dump(exclude={"preset"})), body.preset
    )
    snap = db.get(DatasetSnapshot, model.snapshot_id) if model.snapshot_id is not None else None
    specs = recorded_evaluations.expand(db, [spec], snap) if snap is not None else [spec]
    created = [
        service.create_eval_job(
            db, model=model, spec=s, user_id=user.id, max_attempts=request.app.state.settings.job_max_attempts
        )
        for s in specs or [spec]
    ]
    queue_committed(request, db, [job for job, _ in created])
    return evaluation_public(db, created[0][1])
