"""Dataset snapshots: immutable, named; created from the current labels and a feedback
setting, frozen (normalizer in degrees) into storage for training workers."""

from __future__ import annotations

from fastapi import APIRouter, Request
from sqlalchemy import select

from backend.api.deps import CurrentUser, SessionDep, end_write_turn
from backend.api.routes.drives import storage_of
from backend.models import DatasetSnapshot, Role
from backend.schemas.base import Id
from backend.schemas.datasets import DatasetCreate, DatasetPublic, DatasetsPublic
from backend.services import access
from backend.services import datasets as dataset_service
from backend.services.labels import LabelFilter

router = APIRouter(tags=["datasets"])


@router.get("/projects/{project_id}/datasets", response_model=DatasetsPublic)
def list_datasets(project_id: Id, db: SessionDep, user: CurrentUser) -> DatasetsPublic:
    access.require_project(db, user, project_id)
    rows = db.scalars(
        select(DatasetSnapshot)
        .where(DatasetSnapshot.project_id == project_id, DatasetSnapshot.status != "building")
        .order_by(DatasetSnapshot.id)
    )
    return DatasetsPublic(items=[DatasetPublic.model_validate(r) for r in rows])


@router.post("/projects/{project_id}/datasets", response_model=DatasetPublic, status_code=201)
def create_dataset(
    project_id: Id, body: DatasetCreate, request: Request, db: SessionDep, user: CurrentUser
) -> DatasetPublic:
    """Admins: freeze a snapshot of the chosen drives' current labels and feedback."""
    access.require_project(db, user, project_id, Role.admin)
    # the snapshot commits in short transactions of its own: other writers go ahead meanwhile
    end_write_turn(request, db)
    snap_id = dataset_service.create_snapshot_in_steps(
        request.app.state.engine,
        storage_of(request),
        project_id=project_id,
        user_id=user.id,
        name=body.name,
        drive_ids=body.drive_ids,
        setting_name=body.feedback_setting,
        setting_version=body.feedback_version,
        params=None,
        fps=body.fps,
        split=body.split.model_dump(),
        labels=LabelFilter(
            annotator_ids=body.labels.annotator_ids,
            review=body.labels.review,
            include_synthetic=body.labels.include_synthetic,
        ),
        rounds=body.rounds,
    )
    return DatasetPublic.model_validate(db.get(DatasetSnapshot, snap_id))


@router.get("/datasets/{dataset_id}", response_model=DatasetPublic)
def get_dataset(dataset_id: Id, db: SessionDep, user: CurrentUser) -> DatasetPublic:
    return DatasetPublic.model_validate(access.require_snapshot(db, user, dataset_id))
