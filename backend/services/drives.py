"""Drives: atomic ingest into storage + database, frame chunks and thumbnails for the
browser, soft delete and restore.

Storage layout per drive (``drives/<id>/``): the core drive format (drive.json,
telemetry.csv, frames/%06d.jpg) that workers read with ``Storage.local_dir``, plus
``chunks/index.json`` and ``chunks/%05d.bin`` (consecutive frames' JPEGs concatenated; the
index gives each frame's byte offsets) and ``thumbs.jpg`` (a horizontal strip).

Ingest is all-or-nothing: the import is validated completely in a scratch folder, then
uploaded, then the rows are inserted; any failure removes what was uploaded and rolls the
transaction back.

:func:`ingest_in_steps` (the API's import) never holds the database's write lock for long
(SQLite has one for the whole database): everything is read, checked, packed and uploaded
outside any transaction, and the rows go in as short transactions of ``ROW_BATCH`` frames
or ``MAX_BATCH_SAMPLES`` label samples, under a drive that is hidden while it imports
(``deleted_at`` set, so every reader skips it, and ``meta["importing"]``, so the deleted
drives' listing and restore skip it too). The last transaction shows the drive; a failure
removes its rows (in short transactions too), the accounts made for its annotators and its
files. :func:`discard_abandoned_imports` removes what a killed process left.

Progress stages, in order (each reported at its start, every few percent or ~0.25 s, and at
its end; :class:`backend.importers.Ticker`): ``unpack`` (archive members), ``telemetry``
(rows read), ``frames`` (images checked and copied), ``chunks`` (frames packed for replay),
``upload`` (files stored), ``rows`` (frames inserted), ``labels`` (annotators' passes).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import shutil
import tempfile
from collections.abc import Callable, Iterator
from datetime import timedelta
from pathlib import Path
from typing import Any, cast

import numpy as np
from sqlalchemy import CursorResult, Engine, delete, func, insert, select
from sqlalchemy.orm import Session

from backend.db import session_factory
from backend.domain_errors import Conflict, DomainError, Invalid, Malformed, NotFound, TooLarge
from backend.importers import (
    Imported,
    ImportFailed,
    ImportOptions,
    OptionRefused,
    Source,
    Ticker,
    UnsafeUpload,
    is_archive,
    open_archive,
    read_drive,
)
from backend.importers import TooLarge as ImportTooLarge
from backend.models import Correction, Drive, Frame, LabelingPass, Project, Role, User, utcnow
from backend.services import car_rounds
from backend.services import labels as label_service
from backend.services.project_camera import project_camera
from backend.storage import Storage
from backseat.cameras import ProjectCamera, fit_frames

CHUNK_FRAMES = 32
"""Frames per chunk: 1.6 s at 20 fps, so a few chunks in flight keep 1x replay fed."""
THUMB_WIDTH = 96
MAX_THUMBS = 240
ROW_BATCH = 1000
"""Frame rows per INSERT (a progress report after each)."""

Progress = Callable[[str, int, int], None]

ARCHIVE_SUFFIXES = (".zip", ".tar", ".tgz", ".gz", ".bz2", ".xz", ".tbz", ".txz")
"""A single uploaded file named like this must be an archive."""


def drive_prefix(drive_id: int) -> str:
    return f"drives/{drive_id}"


def import_refused(e: ImportFailed) -> DomainError:
    """A core import error as a domain error: Malformed for an upload that cannot be opened
    safely, TooLarge for one too large, Invalid for a drive that is invalid (naming the file
    and row) or an option refused (naming each option)."""
    if isinstance(e, OptionRefused):
        return option_refused(e)
    where = e.location or "file"
    if isinstance(e, UnsafeUpload):
        return Malformed(str(e), field=where, exact=True, summary=str(e))
    if isinstance(e, ImportTooLarge):
        return TooLarge(str(e), field=where, exact=True, summary=str(e))
    return Invalid(where, str(e), code="invalid_drive", exact=True, summary=str(e))


def option_refused(e: OptionRefused) -> Invalid:
    """Invalid naming each refused import option."""
    (name, why), *rest = e.refused
    return Invalid(name, why, more=rest)


def build_chunks(drive_dir: Path, n: int, progress: Progress | None = None) -> dict[str, Any]:
    """Write chunks/ and thumbs.jpg beside the frames; returns the chunk index. Reports
    stage ``chunks`` in frames (packed, then read for the thumbnail strip)."""
    import cv2

    frames = drive_dir / "frames"
    out = drive_dir / "chunks"
    out.mkdir(exist_ok=True)
    chunks = []
    every = max(1, -(-n // MAX_THUMBS))
    n_thumbs = len(range(0, n, every))
    tick = Ticker(progress or (lambda stage, done, total: None), "chunks", n + n_thumbs)
    for k, start in enumerate(range(0, n, CHUNK_FRAMES)):
        count = min(CHUNK_FRAMES, n - start)
        parts = [(frames / f"{i:06d}.jpg").read_bytes() for i in range(start, start + count)]
        blob = b"".join(parts)
        offsets = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).tolist()
        (out / f"{k:05d}.bin").write_bytes(blob)
        chunks.append(
            {
                "index": k,
                "start": start,
                "count": count,
                "bytes": len(blob),
                "offsets": offsets,
                "etag": hashlib.sha256(blob).hexdigest()[:32],
            }
        )
        tick(start + count)
    index = {"chunk_frames": CHUNK_FRAMES, "n_frames": n, "chunks": chunks}
    (out / "index.json").write_text(json.dumps(index))
    # thumbnail strip: every `every`-th frame, THUMB_WIDTH wide
    thumbs: list[np.ndarray] = []
    for i in range(0, n, every):
        img = cv2.imread(str(frames / f"{i:06d}.jpg"), cv2.IMREAD_COLOR)
        assert img is not None  # validated at import
        # the importers store every frame at the first one's size, so the strip has one height
        h = thumbs[0].shape[0] if thumbs else max(1, round(img.shape[0] * THUMB_WIDTH / img.shape[1]))
        thumbs.append(cv2.resize(img, (THUMB_WIDTH, h), interpolation=cv2.INTER_AREA))
        tick(n + len(thumbs))
    strip = np.concatenate(thumbs, axis=1)
    ok, buf = cv2.imencode(".jpg", strip, [cv2.IMWRITE_JPEG_QUALITY, 80])
    (drive_dir / "thumbs.jpg").write_bytes(buf.tobytes())
    index["thumbnails"] = {
        "every": every,
        "count": len(thumbs),
        "width": THUMB_WIDTH,
        "height": int(strip.shape[0]),
        "etag": hashlib.sha256(buf.tobytes()).hexdigest()[:32],
    }
    (out / "index.json").write_text(json.dumps(index))
    tick.finish()
    return index


def put_dir(storage: Storage, local: Path, prefix: str, progress: Progress) -> None:
    """``Storage.put_dir`` reporting stage ``upload`` in files."""
    files = sorted(p for p in local.rglob("*") if p.is_file())
    tick = Ticker(progress, "upload", len(files))
    for k, file in enumerate(files, 1):
        storage.write_bytes(f"{prefix.strip('/')}/{file.relative_to(local).as_posix()}", file.read_bytes())
        tick(k)
    tick.finish()


def annotator_user(db: Session, name: str) -> User:
    """The (inactive, login-less) account that imported labels of ``name`` belong to."""
    username = name[:64]
    user = db.scalar(select(User).where(User.username == username))
    if user is None:
        user = User(
            username=username,
            password_hash="!imported",  # not an argon2 hash: nobody can log in as it
            role=Role.annotator,
            is_active=False,
            settings={"imported": True},
        )
        db.add(user)
        db.flush()
    return user


def ingest(
    db: Session,
    storage: Storage,
    *,
    project: Project,
    source: Path,
    options: ImportOptions,
    progress: Progress | None = None,
    name: str = "",
) -> Drive:
    """Import ``source`` (an archive, a folder, or a single CSV) as a new drive of ``project``.
    Every path the drive names must resolve inside ``source`` (a folder) or its folder.
    ``name``: the upload's name, for a drive named after nothing better (default: the
    source's). Raises a domain error (4xx naming file/row/field) and leaves nothing behind."""
    report = progress or (lambda stage, done, total: None)
    tag = car_rounds.driven_by(db, project, options)
    with _read_import(source, options, report, name, camera=project_camera(project)) as imp:
        imp.meta = car_rounds.tag_meta(imp.meta, tag)
        drive = _commit_import(db, storage, project=project, imp=imp, report=report)
        car_rounds.join_round(db, drive)
        return drive


@contextlib.contextmanager
def _read_import(
    source: Path, options: ImportOptions, report: Progress, name: str, *, camera: ProjectCamera | None
) -> Iterator[Imported]:
    """The import read and checked in a scratch folder (removed on exit); no database. Its
    frames are checked against the project's ``camera`` (or the format's default), which
    goes into its metadata (:func:`backseat.cameras.fit_frames`)."""
    with tempfile.TemporaryDirectory(prefix="backseat-import-") as tmp:
        work = Path(tmp)
        try:
            if source.is_file() and source.suffix.lower() in ARCHIVE_SUFFIXES and not is_archive(source):
                raise UnsafeUpload(
                    "not a zip or tar archive (truncated, or not what its name says)", file=source.name
                )
            if source.is_file() and source.suffix.lower() != ".csv" and is_archive(source):
                # the archive's whole tree is the upload, each member unpacked when the reader
                # asks for it; a flat one is named after the archive
                src: Source = open_archive(source, work / "src", name=name or source.stem, progress=report)
            else:
                src = Source.of(source, name=name)
            imp = read_drive(src, work / "drive", options, report)
            imp.meta = fit_frames(
                imp.path,
                imp.meta,
                project=camera,
                source_format=imp.source_format,
                resize=options.resize_frames,
                file=source.name if source.is_file() else (name or source.name),
            )
        except ImportFailed as e:
            raise import_refused(e) from None
        yield imp


def _new_drive(project_id: int, imp: Imported, report: Progress) -> Drive:
    """Packs the frames for replay (chunks, thumbnails) and returns the drive's row, unsaved."""
    d = imp.drive
    has_images = any((imp.path / "frames").glob("*.jpg"))
    index = build_chunks(imp.path, len(d), report) if has_images else None
    meta = dict(imp.meta)
    if index is not None:
        meta["thumbnails"] = index["thumbnails"]
        meta["n_chunks"] = len(index["chunks"])
    return Drive(
        project_id=project_id,
        name=str(meta.get("name") or "drive")[:200],
        theta_max_deg=d.theta_max_deg,
        fps=d.fps,
        n_frames=len(d),
        duration_s=d.duration_s,
        has_images=has_images,
        source_format=imp.source_format,
        meta=meta,
    )


def _frame_rows(imp: Imported, drive: Drive) -> Iterator[list[dict[str, Any]]]:
    """The drive's frame rows, ``ROW_BATCH`` at a time."""
    d = imp.drive
    for start in range(0, len(d), ROW_BATCH):
        yield [
            {
                "drive_id": drive.id,
                "index": i,
                "t": float(d.t[i]),
                "theta": float(d.theta[i]),
                "speed": float(d.speed[i]),
                "x": float(d.pose[i, 0]),
                "y": float(d.pose[i, 1]),
                "yaw": float(d.pose[i, 2]),
                "image_key": f"{drive.storage_prefix}/frames/{i:06d}.jpg" if drive.has_images else None,
            }
            for i in range(start, min(start + ROW_BATCH, len(d)))
        ]


def _commit_import(
    db: Session, storage: Storage, *, project: Project, imp: Imported, report: Progress
) -> Drive:
    """The import's rows in the caller's transaction (which the caller commits)."""
    drive = _new_drive(project.id, imp, report)
    db.add(drive)
    db.flush()
    prefix = drive_prefix(drive.id)
    drive.storage_prefix = prefix
    uploaded = False
    try:
        put_dir(storage, imp.path, prefix, report)
        uploaded = True
        tick = Ticker(report, "rows", len(imp.drive))
        for rows in _frame_rows(imp, drive):
            db.execute(insert(Frame), rows)
            tick(rows[-1]["index"] + 1)
        tick.finish()
        if imp.labels:
            tick = Ticker(report, "labels", len(imp.labels))
            for k, (name, corr) in enumerate(imp.labels.items(), 1):
                label_service.import_labels(
                    db, drive=drive, user=annotator_user(db, name), corrections_deg=corr
                )
                tick(k)
        db.flush()
    except BaseException:
        if uploaded or storage.exists(prefix):
            with contextlib.suppress(FileNotFoundError):
                storage.delete(prefix)
        raise
    return drive


after_step: list[Callable[[str, int], None]] = []
"""Called by :func:`ingest_in_steps` after each committed step, with no transaction open:
(``"drive"``, id) once the hidden drive exists, (``"rows"``, frames stored so far),
(``"labels"``, samples of the annotator being stored so far), (``"ready"``, id). Tests
pause or fail an import here."""


def _stepped(step: str, n: int) -> None:
    for hook in list(after_step):
        hook(step, n)


def ingest_in_steps(
    engine: Engine,
    storage: Storage,
    *,
    project_id: int,
    source: Path,
    options: ImportOptions,
    progress: Progress | None = None,
    name: str = "",
) -> int:
    """:func:`ingest` in short transactions of its own (see the module's docstring): the
    caller holds no transaction. Returns the new drive's id; raises like :func:`ingest`
    and leaves nothing behind."""
    report = progress or (lambda stage, done, total: None)
    with session_factory(engine, write=False)() as db:
        project = db.get(Project, project_id)
        camera = project_camera(project)
        tag = car_rounds.driven_by(db, project, options) if project is not None else None
    with _read_import(source, options, report, name, camera=camera) as imp:
        imp.meta = car_rounds.tag_meta(imp.meta, tag)
        drive = _new_drive(project_id, imp, report)
        drive.deleted_at = utcnow()
        drive.meta = {**drive.meta, "importing": True}
        made_users: list[int] = []
        with session_factory(engine, write=True)() as db:
            db.add(drive)
            db.flush()
            drive.storage_prefix = drive_prefix(drive.id)
            db.commit()
            try:
                _stepped("drive", drive.id)
                put_dir(storage, imp.path, drive.storage_prefix, report)
                tick = Ticker(report, "rows", len(imp.drive))
                for rows in _frame_rows(imp, drive):
                    db.execute(insert(Frame), rows)
                    db.commit()
                    tick(rows[-1]["index"] + 1)
                    _stepped("rows", rows[-1]["index"] + 1)
                tick.finish()
                if imp.labels:
                    tick = Ticker(report, "labels", len(imp.labels))
                    for k, (who, corr) in enumerate(imp.labels.items(), 1):
                        user = db.scalar(select(User).where(User.username == who[:64]))
                        if user is None:
                            user = annotator_user(db, who)
                            made_users.append(user.id)
                        _import_labels_in_steps(db, drive, user, corr)
                        db.commit()
                        tick(k)
                drive.deleted_at = None
                drive.meta = {k: v for k, v in drive.meta.items() if k != "importing"}
                db.flush()
                car_rounds.join_round(db, drive)
                db.commit()
            except BaseException:
                db.rollback()
                discard_import(engine, storage, drive.id, made_users)
                raise
        _stepped("ready", drive.id)
        return drive.id


def _import_labels_in_steps(db: Session, drive: Drive, user: User, corrections_deg: np.ndarray) -> None:
    """``labels.import_labels``, committing after each batch of samples."""
    lp = label_service.create_pass(
        db, drive=drive, user=user, device={"device": "import"}, range_deg=None, source="import"
    )
    idx = np.flatnonzero(~np.isnan(corrections_deg))
    samples = [label_service.Sample(int(i), float(corrections_deg[i]), 0.0) for i in idx]
    for seq, start in enumerate(range(0, max(len(samples), 1), label_service.MAX_BATCH_SAMPLES)):
        part = samples[start : start + label_service.MAX_BATCH_SAMPLES]
        label_service.add_batch(
            db, lp=lp, drive=drive, client_batch_id=f"import-{seq}", seq=seq, samples=part, validate=False
        )
        db.commit()
        _stepped("labels", start + len(part))
    lp.completed_at = utcnow()


DISCARD_BATCH = 5000
"""Rows per DELETE when an import is discarded."""


def discard_import(
    engine: Engine, storage: Storage, drive_id: int, user_ids: list[int] | None = None
) -> None:
    """Remove a hidden, importing drive: its rows in short transactions, then the drive,
    the accounts made for its annotators (``user_ids``) that label nothing else, its files."""
    factory = session_factory(engine, write=True)
    for model in (Correction, Frame):
        while True:
            with factory() as db, db.begin():
                ids = select(model.id).where(model.drive_id == drive_id).limit(DISCARD_BATCH)
                done = db.execute(delete(model).where(model.id.in_(ids.scalar_subquery())))
                n = cast("CursorResult[Any]", done).rowcount
            if not n:
                break
    with factory() as db, db.begin():
        drive = db.get(Drive, drive_id)
        if drive is None or not drive.meta.get("importing"):
            return  # not ours to remove
        prefix = drive.storage_prefix
        db.delete(drive)
        db.flush()
        for uid in user_ids or []:
            if (
                db.scalar(select(func.count()).select_from(LabelingPass).where(LabelingPass.user_id == uid))
                == 0
            ):
                user = db.get(User, uid)
                if user is not None and user.settings.get("imported"):
                    db.delete(user)
    if prefix and storage.exists(prefix):
        with contextlib.suppress(FileNotFoundError):
            storage.delete(prefix)


ABANDONED_AFTER = timedelta(hours=6)


def discard_abandoned_imports(
    engine: Engine, storage: Storage, older_than: timedelta = ABANDONED_AFTER
) -> int:
    """Remove the hidden drives of imports started more than ``older_than`` ago (a process
    killed mid-import leaves one). Returns how many."""
    with session_factory(engine, write=False)() as db:
        cutoff = utcnow() - older_than
        ids = [
            d.id
            for d in db.scalars(select(Drive).where(Drive.deleted_at.is_not(None), Drive.created_at < cutoff))
            if d.meta.get("importing")
        ]
    for drive_id in ids:
        discard_import(engine, storage, drive_id)
    return len(ids)


def is_importing(drive: Drive) -> bool:
    """A drive being imported: hidden from every reader, deleted drives' listing included."""
    return bool(drive.meta.get("importing"))


def has_labels(db: Session, drive: Drive) -> bool:
    return db.scalar(select(func.count()).select_from(Correction).where(Correction.drive_id == drive.id)) != 0


def delete_drive(db: Session, storage: Storage, drive: Drive) -> str:
    """Soft-delete a drive with labels (restorable); drop an unlabeled one. Returns which."""
    if has_labels(db, drive):
        drive.deleted_at = utcnow()
        return "soft"
    prefix = drive.storage_prefix
    db.delete(drive)
    db.flush()
    if prefix and storage.exists(prefix):
        storage.delete(prefix)
    return "hard"


def restore_drive(drive: Drive) -> None:
    if drive.deleted_at is None:
        raise Conflict(f"drive {drive.id} is not deleted")
    drive.deleted_at = None


def chunk_index(storage: Storage, drive: Drive) -> dict[str, Any]:
    if not drive.has_images:
        raise NotFound(f"drive {drive.id} is telemetry-only: it has no frames to serve", code="no_frames")
    data: dict[str, Any] = json.loads(storage.read_bytes(f"{drive.storage_prefix}/chunks/index.json"))
    return data


def copy_to_tmp(upload_file: Any, limit: int, dest: Path) -> Path:
    """Stream an upload to disk, refusing more than ``limit`` bytes."""
    total = 0
    with open(dest, "wb") as out:
        while True:
            block = upload_file.read(1 << 20)
            if not block:
                break
            total += len(block)
            if total > limit:
                raise TooLarge(
                    "too large", field="file", exact=True, summary=f"the upload is larger than {limit} bytes"
                )
            out.write(block)
    if total == 0:
        raise Invalid(
            "file", "empty", code="invalid_drive", exact=True, summary="the uploaded file is empty (0 bytes)"
        )
    return dest


def remove_tree(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)
