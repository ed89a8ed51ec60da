"""Assignment at team scale: many drives to many annotators at once, each drive to k of
them (an overlap, so agreement can be measured by design), balanced by the minutes each
annotator still has to label."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api.deps import CurrentUser, SessionDep
from backend.models import Role
from backend.schemas.assignments import AssignmentPublic, BulkAssign, BulkAssignPublic
from backend.schemas.base import Id
from backend.services import access
from backend.services import assignments as assignment_service

router = APIRouter(tags=["assignments"])


@router.post("/projects/{project_id}/assignments", response_model=BulkAssignPublic, status_code=201)
def bulk_assign(project_id: Id, body: BulkAssign, db: SessionDep, user: CurrentUser) -> BulkAssignPublic:
    """Admins: assign each of ``drive_ids`` to ``k`` of ``user_ids`` (members of the project),
    choosing for each drive, longest first, the annotators with the fewest minutes left in
    their queues. Drives that already have some of these annotators keep them (they count
    toward k); nothing is unassigned."""
    project = access.require_project(db, user, project_id, Role.admin)
    created, kept = assignment_service.bulk_assign(
        db, project=project, drive_ids=body.drive_ids, user_ids=body.user_ids, k=body.k
    )
    db.commit()
    return BulkAssignPublic(created=[AssignmentPublic(**a) for a in created], kept=kept)
