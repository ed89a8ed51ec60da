"""The synthetic backseat driver as an annotator (backend.services.synthetic)."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api.deps import CurrentUser, SessionDep
from backend.models import Role
from backend.schemas.base import Id
from backend.schemas.labels import PassPublic
from backend.services import access
from backend.services import synthetic as service

router = APIRouter(tags=["synthetic"])


@router.post("/drives/{drive_id}/synthetic-labels", response_model=PassPublic, status_code=201)
def label_with_synthetic_driver(drive_id: Id, db: SessionDep, user: CurrentUser) -> PassPublic:
    """Admins: have the synthetic backseat driver label every frame of a drive recorded in
    the built-in simulator (422 for any other drive: it needs the track); stored as a pass
    of its own account, marked synthetic. 409 if it has labeled the drive already."""
    drive = access.require_drive(db, user, drive_id, Role.admin)
    lp = service.label_drive(db, drive=drive)
    db.commit()
    return PassPublic.model_validate(lp)
