"""Drives: upload (every supported format), list, read, soft delete, restore, assignments."""

from __future__ import annotations

import logging
import queue
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, Query, Request, UploadFile
from fastapi.responses import StreamingResponse
from sqlalchemy import select

from backend.api.deps import CurrentUser, SessionDep, end_write_turn
from backend.db import session_factory
from backend.domain_errors import DomainError
from backend.errors import ApiError, api_error, disk_full, not_found
from backend.importers import ImportFailed, ImportOptions, OptionRefused, authors_labels_for, check_options
from backend.importers.options import DriveImportForm, to_core
from backend.importers.registry import DriveFormatsPublic, served
from backend.models import Drive, DriveAssignment, Role, User
from backend.schemas.assignments import AssignmentCreate, AssignmentPublic, AssignmentsPublic
from backend.schemas.base import Id
from backend.schemas.drives import DeleteResult, DriveImportProgress, DrivePublic, DrivesPublic
from backend.schemas.errors import ErrorResponse
from backend.schemas.labels import PassPublic
from backend.services import access
from backend.services import drives as drive_service
from backend.services import labels as label_service
from backend.storage import Storage
from backseat.formats.paths import relative_parts

router = APIRouter(tags=["drives"])
log = logging.getLogger(__name__)

MAX_UPLOAD_BYTES = 4 * 1024**3


def _progress_line_schema() -> dict[str, Any]:
    """DriveImportProgress's JSON schema for the NDJSON response, its nested models referred
    to in components/schemas (DrivePublic and ErrorDetail are there: other routes answer with
    them; tests/backend/test_import_options.py checks every reference resolves)."""
    schema = DriveImportProgress.model_json_schema(
        ref_template="#/components/schemas/{model}", mode="serialization"
    )
    schema.pop("$defs", None)
    return schema


_NDJSON = _progress_line_schema()


def _check_sign(sign: int) -> None:
    if sign not in (1, -1):
        raise ApiError(
            422,
            "validation_error",
            "body.steering_sign: must be 1 or -1",
            details=[{"field": "body.steering_sign", "message": "must be 1 or -1"}],
        )


def storage_of(request: Request) -> Storage:
    st = getattr(request.app.state, "storage", None)
    if st is None:
        st = request.app.state.storage = Storage.from_settings(request.app.state.settings)
    return st


def public(drive: Drive) -> DrivePublic:
    out = DrivePublic.model_validate(drive)
    return out


@router.get("/projects/{project_id}/drives", response_model=DrivesPublic)
def list_drives(
    project_id: Id, db: SessionDep, user: CurrentUser, include_deleted: bool = False
) -> DrivesPublic:
    """Drives of a project. ``include_deleted`` (admins): soft-deleted drives too."""
    access.require_project(db, user, project_id, Role.admin if include_deleted else Role.viewer)
    q = select(Drive).where(Drive.project_id == project_id).order_by(Drive.id)
    if not include_deleted:
        q = q.where(Drive.deleted_at.is_(None))
    # a drive being imported is hidden like a deleted one, and is not among the deleted ones
    return DrivesPublic(items=[public(d) for d in db.scalars(q) if not drive_service.is_importing(d)])


@router.get("/drive-formats", response_model=DriveFormatsPublic)
def drive_formats(user: CurrentUser) -> DriveFormatsPublic:
    """The import formats and options: what each format's upload holds, which options it
    refuses and why. The upload form is built from this; the upload route and the CLI
    validate against the same registry."""
    return served()


def _upload_path(tmp: Path, filename: str | None, k: int, seen: set[str]) -> Path:
    """Where an uploaded file goes: its relative path kept (``IMG/x.jpg`` stays in
    ``IMG/``), refused if it would leave the upload."""
    raw = filename or f"upload-{k}"
    try:
        rel = relative_parts(raw, file=raw, field="file")
    except ImportFailed:
        raise ApiError(
            422,
            "invalid_drive",
            f"file {raw!r:.200}: an uploaded file's name must be a relative path inside the upload",
            details=[{"field": "file", "message": "not a relative path inside the upload"}],
        ) from None
    if any(part in ("..", ".") for part in rel.parts):
        raise ApiError(
            422,
            "invalid_drive",
            f"file {raw!r:.200}: '..' and '.' are not allowed in an uploaded file's name",
            details=[{"field": "file", "message": "not a relative path inside the upload"}],
        )
    key = rel.as_posix()
    if key in seen:
        raise ApiError(
            422,
            "invalid_drive",
            f"file {key!r:.200} is uploaded twice",
            details=[{"field": "file", "message": "uploaded twice"}],
        )
    seen.add(key)
    dest = tmp / rel
    dest.parent.mkdir(parents=True, exist_ok=True)
    return dest


@router.post(
    "/projects/{project_id}/drives",
    response_model=DrivePublic,
    status_code=201,
    responses={
        200: {
            "description": "with stream=true: one DriveImportProgress JSON object per line; the last has "
            "stage done (with the drive) or error (the same code, message and details as a 4xx answer)",
            # schema: for OpenAPI 3.1 generators; itemSchema: OpenAPI 3.2's sequential media types
            "content": {"application/x-ndjson": {"schema": _NDJSON, "itemSchema": _NDJSON}},
        },
        400: {
            "model": ErrorResponse,
            "description": "the upload cannot be opened safely (not an archive, "
            "links, members that leave it)",
        },
        413: {"model": ErrorResponse, "description": "too large, or too many archive members"},
    },
)
def upload_drive(
    project_id: Id,
    request: Request,
    db: SessionDep,
    user: CurrentUser,
    options: Annotated[DriveImportForm, Form()],
    file: Annotated[
        list[UploadFile],
        File(
            description="an archive (zip/tar), a CSV, or several files with their relative paths "
            "(video + CSV; driving_log.csv + IMG/...)"
        ),
    ],
    stream: bool = Query(False, description="answer with NDJSON progress lines, the last one has the drive"),
) -> Any:
    """Import a drive (admins). Validation errors are 4xx naming the file, row and field;
    a failed import leaves nothing behind. Every path the drive names (image columns, tub
    records, archive members, uploaded file names) must stay inside the upload.

    GET /api/drive-formats lists the formats and the options each refuses (a 422 naming the
    field when given). fps only applies to a source without timestamps: one with them
    refuses it. Neutral values (steering_sign 1, fps 0, empty, off) are always accepted."""
    project = access.require_project(db, user, project_id, Role.admin)
    settings = request.app.state.settings
    opts = to_core(options, default_theta_max_deg=settings.theta_max_deg)
    try:
        check_options(opts)
    except OptionRefused as e:
        raise drive_service.option_refused(e) from None
    except ImportFailed as e:
        raise drive_service.import_refused(e) from None
    storage = storage_of(request)
    # The import commits in short transactions of its own: other writers go ahead meanwhile.
    end_write_turn(request, db)
    tmp = Path(tempfile.mkdtemp(prefix="backseat-upload-"))
    try:
        paths: list[Path] = []
        seen: set[str] = set()
        for k, f in enumerate(file):
            paths.append(
                drive_service.copy_to_tmp(f.file, MAX_UPLOAD_BYTES, _upload_path(tmp, f.filename, k, seen))
            )
        src = paths[0] if len(paths) == 1 and paths[0].parent == tmp else tmp
        upload_name = paths[0].stem
    except BaseException:
        drive_service.remove_tree(tmp)
        raise
    if not stream:
        try:
            drive_id = drive_service.ingest_in_steps(
                request.app.state.engine,
                storage,
                project_id=project.id,
                source=src,
                options=opts,
                name=upload_name,
            )
        finally:
            drive_service.remove_tree(tmp)
        drive = db.get(Drive, drive_id)
        assert drive is not None
        return public(drive)
    return StreamingResponse(
        _stream_import(request, project.id, src, tmp, opts, storage, upload_name),
        media_type="application/x-ndjson",
    )


def _stream_import(
    request: Request,
    project_id: Id,
    src: Path,
    tmp: Path,
    opts: ImportOptions,
    storage: Storage,
    upload_name: str,
) -> Iterator[bytes]:
    events: queue.Queue[DriveImportProgress | None] = queue.Queue()

    def progress(stage: str, done: int, total: int) -> None:
        events.put(DriveImportProgress(stage=stage, done=done, total=total))

    def work() -> None:
        engine = request.app.state.engine
        try:
            with session_factory(engine, write=False)() as db:
                try:
                    drive_id = drive_service.ingest_in_steps(
                        engine,
                        storage,
                        project_id=project_id,
                        source=src,
                        options=opts,
                        progress=progress,
                        name=upload_name,
                    )
                    drive = db.get(Drive, drive_id)
                    assert drive is not None
                    events.put(DriveImportProgress(stage="done", done=1, total=1, drive=public(drive)))
                except (ApiError, DomainError) as exc:
                    db.rollback()
                    e = exc if isinstance(exc, ApiError) else api_error(exc)
                    events.put(
                        DriveImportProgress(
                            stage="error",
                            error={"code": e.code, "message": e.message, "details": e.details},
                        )
                    )
                except Exception as e:  # noqa: BLE001 - reported to the client, nothing half-written
                    db.rollback()
                    full = disk_full(e)
                    if full is None:  # a bug, not the input: logged, and no server detail in the answer
                        log.exception("drive import failed")
                    code, message = (
                        (full.code, full.message)
                        if full
                        else ("internal_error", "the import failed on the server; nothing was kept")
                    )
                    events.put(
                        DriveImportProgress(
                            stage="error", error={"code": code, "message": message, "details": []}
                        )
                    )
        finally:
            drive_service.remove_tree(tmp)
            events.put(None)

    threading.Thread(target=work, daemon=True).start()
    while True:
        ev = events.get()
        if ev is None:
            return
        yield (ev.model_dump_json() + "\n").encode()


@router.get("/drives/{drive_id}", response_model=DrivePublic)
def get_drive(drive_id: Id, db: SessionDep, user: CurrentUser) -> DrivePublic:
    return public(access.require_drive(db, user, drive_id))


@router.delete("/drives/{drive_id}", response_model=DeleteResult)
def delete_drive(drive_id: Id, request: Request, db: SessionDep, user: CurrentUser) -> DeleteResult:
    """Admins. A drive with labels is soft-deleted (restorable); one without is removed."""
    drive = access.require_drive(db, user, drive_id, Role.admin)
    how = drive_service.delete_drive(db, storage_of(request), drive)
    db.commit()
    return DeleteResult(drive_id=drive_id, deleted=how)


@router.post("/drives/{drive_id}/restore", response_model=DrivePublic)
def restore_drive(drive_id: Id, db: SessionDep, user: CurrentUser) -> DrivePublic:
    """Admins: bring back a soft-deleted drive with its labels."""
    drive = access.require_drive(db, user, drive_id, Role.admin, include_deleted=True)
    drive_service.restore_drive(drive)
    db.commit()
    return public(drive)


@router.post("/drives/{drive_id}/labels/import", response_model=PassPublic, status_code=201)
def import_drive_labels(
    drive_id: Id,
    db: SessionDep,
    user: CurrentUser,
    file: Annotated[UploadFile, File(description="an authors' 15-column CSV of this drive")],
    annotator: Annotated[str, Form(min_length=1, max_length=64)],
    steering_sign: Annotated[int, Form(description="1, or -1 when positive means left")] = 1,
) -> PassPublic:
    """Admins: attach another labeling pass of an imported authors' drive, matched frame by
    frame by image timestamp, as annotator ``annotator``."""
    drive = access.require_drive(db, user, drive_id, Role.admin)
    _check_sign(steering_sign)
    if "timestamp0" not in drive.meta:
        raise ApiError(
            422, "validation_error", f"drive {drive_id} was not imported from the authors' CSV format"
        )
    with tempfile.TemporaryDirectory() as tmp:
        path = drive_service.copy_to_tmp(
            file.file, MAX_UPLOAD_BYTES, Path(tmp) / (Path(file.filename or "x.csv").name)
        )
        from backend.services.feedback import drive_telemetry

        t, _ = drive_telemetry(db, drive.id)
        try:
            corr = authors_labels_for(float(drive.meta["timestamp0"]), t, path, sign=steering_sign)
        except ImportFailed as e:
            raise drive_service.import_refused(e) from None
    lp = label_service.import_labels(
        db, drive=drive, user=drive_service.annotator_user(db, annotator), corrections_deg=corr
    )
    db.commit()
    return PassPublic.model_validate(lp)


@router.get("/drives/{drive_id}/assignments", response_model=AssignmentsPublic)
def list_assignments(drive_id: Id, db: SessionDep, user: CurrentUser) -> AssignmentsPublic:
    access.require_drive(db, user, drive_id)
    rows = db.execute(
        select(DriveAssignment, User.username)
        .join(User, User.id == DriveAssignment.user_id)
        .where(DriveAssignment.drive_id == drive_id)
    ).all()
    return AssignmentsPublic(
        items=[
            AssignmentPublic(drive_id=a.drive_id, user_id=a.user_id, username=n, assigned_at=a.assigned_at)
            for a, n in rows
        ]
    )


@router.post("/drives/{drive_id}/assignments", response_model=AssignmentPublic, status_code=201)
def assign_drive(drive_id: Id, body: AssignmentCreate, db: SessionDep, user: CurrentUser) -> AssignmentPublic:
    """Admins: put the drive in an annotator's queue (they must be a project member)."""
    drive = access.require_drive(db, user, drive_id, Role.admin)
    target = db.get(User, body.user_id)
    if target is None or access.project_role(db, target, drive.project_id) is None:
        raise ApiError(
            422,
            "validation_error",
            f"body.user_id: user {body.user_id} is not a member of this project",
            details=[{"field": "body.user_id", "message": "not a project member"}],
        )
    a = db.get(DriveAssignment, (drive_id, body.user_id))
    if a is None:
        a = DriveAssignment(drive_id=drive_id, user_id=body.user_id)
        db.add(a)
        db.flush()
    db.commit()
    return AssignmentPublic(
        drive_id=drive_id, user_id=target.id, username=target.username, assigned_at=a.assigned_at
    )


@router.delete("/drives/{drive_id}/assignments/{user_id}", status_code=204)
def unassign_drive(drive_id: Id, user_id: Id, db: SessionDep, user: CurrentUser) -> None:
    access.require_drive(db, user, drive_id, Role.admin)
    a = db.get(DriveAssignment, (drive_id, user_id))
    if a is None:
        raise not_found(f"assignment of drive {drive_id} to user {user_id}")
    db.delete(a)
    db.commit()
