"""Labeling: passes, idempotent correction batches, labels and their history, coverage,
the annotator's queue and input settings."""

from __future__ import annotations

from fastapi import APIRouter, Query
from sqlalchemy import case, func, select

from backend.api.deps import CurrentUser, SessionDep
from backend.errors import ApiError
from backend.models import (
    Correction,
    Drive,
    DriveAssignment,
    LabelBatch,
    LabelEdit,
    LabelingPass,
    ReviewEvent,
    Role,
    User,
    utcnow,
)
from backend.schemas.base import INT32_MAX, Id
from backend.schemas.drives import DrivePublic
from backend.schemas.labels import (
    BatchResult,
    CorrectionBatch,
    CorrectionHistoryItem,
    CoveragePublic,
    DriveCoveragePublic,
    InputSettings,
    LabelEditCreate,
    LabelEditPublic,
    LabelHistoryPublic,
    LabelsPublic,
    LabelTake,
    LabelTakesPublic,
    PassCreate,
    PassesPublic,
    PassHistoryEvent,
    PassHistoryPublic,
    PassPublic,
    QueueItem,
    QueuePublic,
    ReopenCreate,
    ReviewCreate,
    ReviewItem,
    ReviewsPublic,
)
from backend.services import access
from backend.services import labels as label_service
from backend.services.labels import as_dict
from backend.services.synthetic import SOURCE as SYNTHETIC

router = APIRouter(tags=["labels"])


@router.post("/drives/{drive_id}/passes", response_model=PassPublic, status_code=201)
def create_pass(drive_id: Id, body: PassCreate, db: SessionDep, user: CurrentUser) -> PassPublic:
    """Start a labeling pass over an assigned drive with the input device it declares;
    corrections are then checked against ``device.range_deg``. Your newest open pass of the
    drive that holds no batch yet (same range) is handed back instead of a new one: opening
    the drive in another browser made an empty pass on every visit. Two browsers sharing it
    is safe: a clash of batch numbers is a 409 ``seq_conflict`` the client renumbers."""
    drive = access.require_labeler(db, user, drive_id)
    empty = db.scalars(
        select(LabelingPass)
        .where(
            LabelingPass.drive_id == drive.id,
            LabelingPass.user_id == user.id,
            LabelingPass.source == "app",
            LabelingPass.completed_at.is_(None),
            LabelingPass.n_batches == 0,
            LabelingPass.range_deg == body.device.range_deg,
        )
        .order_by(LabelingPass.id.desc())
        .limit(1)
    ).first()
    if empty is not None:
        empty.device = body.device.model_dump()  # the browser that labels next
        lp = empty
    else:
        lp = label_service.create_pass(
            db, drive=drive, user=user, device=body.device.model_dump(), range_deg=body.device.range_deg
        )
    db.commit()
    return PassPublic.model_validate(lp)


@router.get("/drives/{drive_id}/passes", response_model=PassesPublic)
def list_passes(drive_id: Id, db: SessionDep, user: CurrentUser, mine: bool = False) -> PassesPublic:
    access.require_drive(db, user, drive_id)
    q = select(LabelingPass).where(LabelingPass.drive_id == drive_id).order_by(LabelingPass.id)
    if mine:
        q = q.where(LabelingPass.user_id == user.id)
    return PassesPublic(items=[PassPublic.model_validate(p) for p in db.scalars(q)])


@router.post("/passes/{pass_id}/batches", response_model=BatchResult)
def post_batch(pass_id: Id, body: CorrectionBatch, db: SessionDep, user: CurrentUser) -> BatchResult:
    """Store a batch of corrections of the caller's own pass. Idempotent by ``batch_id``:
    a retry returns the original result with ``duplicate: true`` and stores nothing."""
    lp, drive = access.require_pass(db, user, pass_id)
    if not access.can_label(db, user, drive):
        raise ApiError(403, "forbidden", f"drive {drive.id} is no longer assigned to you")
    samples = [label_service.Sample(s.frame, s.c_deg, s.client_t) for s in body.samples]
    result = label_service.add_batch(
        db,
        lp=lp,
        drive=drive,
        client_batch_id=body.batch_id,
        seq=body.seq,
        samples=samples,
        take=body.take,
    )
    db.commit()
    return BatchResult(**result)


@router.post("/passes/{pass_id}/complete", response_model=PassPublic)
def complete_pass(pass_id: Id, db: SessionDep, user: CurrentUser) -> PassPublic:
    """Mark the caller's pass complete (the drive counts as labeled by them). A pass a
    reviewer rejected is submitted for review again."""
    lp, _drive = access.require_pass(db, user, pass_id)
    if lp.completed_at is None or lp.review_status == "rejected":
        lp.completed_at = utcnow()
        lp.review_status = None
        lp.reviewed_at = None
    db.commit()
    return PassPublic.model_validate(lp)


@router.get("/drives/{drive_id}/labels", response_model=LabelsPublic)
def get_labels(drive_id: Id, db: SessionDep, user: CurrentUser) -> LabelsPublic:
    """Each annotator's current correction per frame, in degrees (null: unlabeled)."""
    drive = access.require_drive(db, user, drive_id)
    per = label_service.current_corrections(db, [drive.id]).get(drive.id, {})
    names = as_dict(db.execute(select(User.id, User.username).where(User.id.in_(list(per) or [-1]))).all())
    return LabelsPublic(
        drive_id=drive_id,
        annotators={names[u]: [None if v != v else float(v) for v in arr] for u, arr in per.items()},
    )


@router.get("/drives/{drive_id}/labels/history", response_model=LabelHistoryPublic)
def label_history(
    drive_id: Id,
    db: SessionDep,
    user: CurrentUser,
    start: int = Query(0, ge=0, le=INT32_MAX),
    count: int = Query(100, ge=1, le=5000),
) -> LabelHistoryPublic:
    """Every sample ever received for frames [start, start+count), superseded ones too."""
    access.require_drive(db, user, drive_id)
    rows = db.execute(
        select(Correction, LabelingPass.number, LabelBatch.seq, User.username)
        .join(LabelingPass, LabelingPass.id == Correction.pass_id)
        .join(LabelBatch, LabelBatch.id == Correction.batch_id)
        .join(User, User.id == Correction.user_id)
        .where(
            Correction.drive_id == drive_id,
            Correction.frame_index >= start,
            Correction.frame_index < start + count,
        )
        .order_by(Correction.frame_index, Correction.order_key)
    ).all()
    return LabelHistoryPublic(
        drive_id=drive_id,
        items=[
            CorrectionHistoryItem(
                frame=c.frame_index,
                c_deg=c.c_deg,
                client_t=c.client_t,
                pass_number=n,
                seq=s,
                current=c.current,
                username=u,
            )
            for c, n, s, u in rows
        ],
    )


@router.get("/drives/{drive_id}/labels/takes", response_model=LabelTakesPublic)
def label_takes(
    drive_id: Id, db: SessionDep, user: CurrentUser, limit: int = Query(20, ge=1, le=200)
) -> LabelTakesPublic:
    """Your takes on the drive (one press of play while recording, as the labeling app sent
    them), the last received first: the frames each labeled and how many still hold its label.
    The labeling page undoes the last take that still does after a reload."""
    access.require_drive(db, user, drive_id)
    rows = db.execute(
        select(
            LabelBatch.take,
            LabelBatch.pass_id,
            func.min(Correction.frame_index),
            func.max(Correction.frame_index),
            func.count(func.distinct(Correction.frame_index)),
            func.count(func.distinct(case((Correction.current.is_(True), Correction.frame_index)))),
            func.max(LabelBatch.received_at),
        )
        .join(LabelBatch, LabelBatch.id == Correction.batch_id)
        .where(
            Correction.drive_id == drive_id,
            Correction.user_id == user.id,
            LabelBatch.take.is_not(None),
        )
        .group_by(LabelBatch.pass_id, LabelBatch.take)
        .order_by(func.max(LabelBatch.id).desc())
        .limit(limit)
    ).all()
    return LabelTakesPublic(
        drive_id=drive_id,
        items=[
            LabelTake(take=t, pass_id=p, start=a, end=b, frames=n, current_frames=cur, received_at=at)
            for t, p, a, b, n, cur, at in rows
        ],
    )


@router.get("/drives/{drive_id}/coverage", response_model=DriveCoveragePublic)
def drive_coverage(drive_id: Id, db: SessionDep, user: CurrentUser) -> DriveCoveragePublic:
    """Frames labeled and completion per annotator."""
    drive = access.require_drive(db, user, drive_id)
    return DriveCoveragePublic(
        drive_id=drive_id, items=[CoveragePublic(**c) for c in label_service.coverage(db, drive)]
    )


@router.get("/me/queue", response_model=QueuePublic)
def my_queue(db: SessionDep, user: CurrentUser) -> QueuePublic:
    """The drives assigned to the caller, with how far they got."""
    rows = db.execute(
        select(Drive, DriveAssignment.assigned_at)
        .join(DriveAssignment, DriveAssignment.drive_id == Drive.id)
        .where(DriveAssignment.user_id == user.id, Drive.deleted_at.is_(None))
        .order_by(DriveAssignment.assigned_at, Drive.id)
    ).all()
    ids = [d.id for d, _ in rows]
    counts = as_dict(
        db.execute(
            select(Correction.drive_id, func.count(func.distinct(Correction.frame_index)))
            .where(
                Correction.user_id == user.id,
                Correction.current.is_(True),
                Correction.drive_id.in_(ids or [-1]),
            )
            .group_by(Correction.drive_id)
        ).all()
    )
    # The latest completed pass of each drive decides: done unless a reviewer rejected it.
    latest: dict[int, LabelingPass] = {}
    for lp in db.scalars(
        select(LabelingPass)
        .where(
            LabelingPass.user_id == user.id,
            LabelingPass.completed_at.is_not(None),
            LabelingPass.drive_id.in_(ids or [-1]),
        )
        .order_by(LabelingPass.completed_at, LabelingPass.id)
    ):
        latest[lp.drive_id] = lp
    synthetic = set(
        db.scalars(
            select(LabelingPass.drive_id).where(
                LabelingPass.source == SYNTHETIC, LabelingPass.drive_id.in_(ids or [-1])
            )
        )
    )
    items = []
    for d, at in rows:
        if access.project_role(db, user, d.project_id) not in (Role.annotator, Role.admin):
            continue
        n = int(counts.get(d.id, 0))
        last = latest.get(d.id)
        items.append(
            QueueItem(
                drive=DrivePublic.model_validate(d),
                labeled_frames=n,
                fraction=n / d.n_frames if d.n_frames else 0.0,
                completed=last is not None and last.review_status != "rejected",
                assigned_at=at,
                review_status=last.review_status if last else None,
                review_comment=last.review_comment if last else "",
                synthetic_labels=d.id in synthetic,
            )
        )
    return QueuePublic(items=items)


@router.get("/me/input-settings", response_model=InputSettings)
def get_input_settings(user: CurrentUser) -> InputSettings:
    """The caller's labeling input calibration (defaults until saved)."""
    return InputSettings(**(user.settings or {}).get("input", {}))


@router.put("/me/input-settings", response_model=InputSettings)
def put_input_settings(body: InputSettings, db: SessionDep, user: CurrentUser) -> InputSettings:
    user.settings = {**(user.settings or {}), "input": body.model_dump()}
    db.add(user)
    db.commit()
    return body


@router.post("/passes/{pass_id}/review", response_model=PassPublic)
def review_pass(pass_id: Id, body: ReviewCreate, db: SessionDep, user: CurrentUser) -> PassPublic:
    """Project admins (the reviewers): approve a completed pass, or reject it with a comment,
    which puts the drive back in the annotator's queue with that comment."""
    lp, drive = access.require_pass(db, user, pass_id, own=False)
    access.require_project(db, user, drive.project_id, Role.admin)
    label_service.review_pass(db, lp=lp, reviewer=user, status=body.status, comment=body.comment)
    db.commit()
    return PassPublic.model_validate(lp)


@router.post("/passes/{pass_id}/reopen", response_model=PassPublic)
def reopen_pass(pass_id: Id, body: ReopenCreate, db: SessionDep, user: CurrentUser) -> PassPublic:
    """Unlock an approved pass (approved work is locked: its labels cannot be changed) so that
    it can be edited; it goes back to review. Project admins, or the pass's own annotator.
    409 when the pass is not approved."""
    lp, drive = access.require_pass(db, user, pass_id, own=False)
    if lp.user_id != user.id:
        access.require_project(db, user, drive.project_id, Role.admin)
    label_service.reopen_pass(db, lp=lp, user=user, comment=body.comment)
    db.commit()
    return PassPublic.model_validate(lp)


@router.get("/passes/{pass_id}/history", response_model=PassHistoryPublic)
def pass_history(pass_id: Id, db: SessionDep, user: CurrentUser) -> PassHistoryPublic:
    """Who did what to a pass, oldest first: approvals, rejections and reopens, the labels its
    annotator sent on the drive and their clears and undos; ``after_approval`` marks what was
    changed after it was first approved. Project admins, or the pass's own annotator."""
    lp, drive = access.require_pass(db, user, pass_id, own=False)
    if lp.user_id != user.id:
        access.require_project(db, user, drive.project_id, Role.admin)
    return PassHistoryPublic(
        pass_id=lp.id,
        drive_id=lp.drive_id,
        user_id=lp.user_id,
        review_status=lp.review_status,
        events=[PassHistoryEvent(**e) for e in label_service.pass_history(db, lp=lp)],
    )


@router.get("/projects/{project_id}/reviews", response_model=ReviewsPublic)
def list_reviews(
    project_id: Id,
    db: SessionDep,
    user: CurrentUser,
    status: str = Query("pending", pattern="^(pending|approved|rejected|all)$"),
    synthetic: bool = Query(
        False, description="also the synthetic backseat driver's passes (left out by default)"
    ),
) -> ReviewsPublic:
    """The review queue: completed passes of the project's drives (``pending``: not reviewed
    yet), oldest first; the synthetic driver's passes only when asked for. Project admins only."""
    access.require_project(db, user, project_id, Role.admin)
    q = (
        select(LabelingPass, Drive.name, Drive.n_frames, User.username)
        .join(Drive, Drive.id == LabelingPass.drive_id)
        .join(User, User.id == LabelingPass.user_id)
        .where(
            Drive.project_id == project_id,
            Drive.deleted_at.is_(None),
            LabelingPass.completed_at.is_not(None),
        )
        .order_by(LabelingPass.completed_at, LabelingPass.id)
    )
    if status == "pending":
        q = q.where(LabelingPass.review_status.is_(None))
    elif status != "all":
        q = q.where(LabelingPass.review_status == status)
    if not synthetic:
        q = q.where(LabelingPass.source != SYNTHETIC)
    rows = db.execute(q).all()
    reopened = set(
        db.scalars(
            select(ReviewEvent.pass_id).where(
                ReviewEvent.action == "reopened", ReviewEvent.pass_id.in_([r[0].id for r in rows] or [-1])
            )
        )
    )
    return ReviewsPublic(
        items=[
            ReviewItem(
                pass_id=lp.id,
                pass_number=lp.number,
                drive_id=lp.drive_id,
                drive_name=name,
                n_frames=n,
                user_id=lp.user_id,
                username=u,
                labeled_frames=lp.labeled_frames,
                completed_at=lp.completed_at,
                review_status=lp.review_status,
                review_comment=lp.review_comment,
                reviewed_at=lp.reviewed_at,
                synthetic=lp.source == SYNTHETIC,
                reopened=lp.id in reopened,
            )
            for lp, name, n, u in rows
        ]
    )


def _edit_public(e: LabelEdit) -> LabelEditPublic:
    return LabelEditPublic(
        id=e.id,
        drive_id=e.drive_id,
        kind=e.kind,
        start=e.start,
        end=e.end,
        changed_frames=int(e.changes.get("frames", 0)),
        undoes=e.undoes,
        created_at=e.created_at,
    )


@router.post("/drives/{drive_id}/labels/edits", response_model=LabelEditPublic, status_code=201)
def edit_labels(drive_id: Id, body: LabelEditCreate, db: SessionDep, user: CurrentUser) -> LabelEditPublic:
    """Revert (each frame back to its previous kept label) or clear your own labels on the
    frames [start, end]. Nothing is deleted: the history keeps every sample, and
    ``POST .../labels/undo`` undoes the edit."""
    drive = access.require_labeler(db, user, drive_id)
    e = label_service.edit_labels(db, drive=drive, user=user, kind=body.kind, start=body.start, end=body.end)
    db.commit()
    return _edit_public(e)


@router.post("/drives/{drive_id}/labels/undo", response_model=LabelEditPublic, status_code=201)
def undo_label_edit(drive_id: Id, db: SessionDep, user: CurrentUser) -> LabelEditPublic:
    """Undo your last revert or clear on this drive (409 when there is none)."""
    drive = access.require_labeler(db, user, drive_id)
    e = label_service.undo_edit(db, drive=drive, user=user)
    db.commit()
    return _edit_public(e)
