"""Dataset snapshots: freeze which drives, which label version and the feedback (with its
normalizer in degrees) into ``snapshots/<id>/`` (see :mod:`backseat.snapshot`).

:func:`create_snapshot_in_steps` (the API's) never holds the database's write lock for
long: the labels are read in a read transaction, the row goes in as ``building`` (hidden
from readers) in a short one, the files are written outside any, and a last short one
makes it ``ready``; a failure removes the row and the files."""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.db import session_factory
from backend.domain_errors import Conflict, Invalid
from backend.models import DatasetSnapshot, Drive, Project, User
from backend.services import feedback as feedback_service
from backend.services.labels import LabelFilter
from backend.services.rounds import drive_round
from backend.storage import Storage
from backseat.snapshot import SnapshotDrive, write_snapshot


def snapshot_prefix(snapshot_id: int) -> str:
    return f"snapshots/{snapshot_id}"


@dataclass
class _Plan:
    snap: DatasetSnapshot
    """unsaved, ``building``"""
    drives: list[SnapshotDrive]
    write: dict[str, Any]
    """write_snapshot's keyword arguments but snapshot_id"""


def _plan(
    db: Session,
    *,
    project: Project,
    user: User,
    name: str,
    drive_ids: Sequence[int] | None,
    setting_name: str,
    setting_version: int | None,
    params: dict[str, Any] | None,
    fps: float | None,
    split: dict[str, Any],
    labels: LabelFilter | None,
    rounds: Sequence[int] | None,
) -> _Plan:
    """Everything the snapshot holds, read from the database (reads only)."""
    q = select(Drive).where(Drive.project_id == project.id, Drive.deleted_at.is_(None)).order_by(Drive.id)
    if drive_ids is not None:
        q = q.where(Drive.id.in_(drive_ids))
    drives = list(db.scalars(q))
    if drive_ids is not None:
        missing = sorted(set(drive_ids) - {d.id for d in drives})
        if missing:
            raise Invalid("drive_ids", f"drives {missing} are not drives of project {project.name!r}")
    if rounds is not None:
        drives = [d for d in drives if drive_round(d.meta) in set(rounds)]
    if params is not None:
        setting_info: dict[str, Any] = {"name": None, "version": None}
        p = feedback_service.check_params(params)
    else:
        setting = feedback_service.get_setting(db, project, setting_name, setting_version)
        setting_info = {"name": setting.name, "version": setting.version}
        p = setting.params
    labels = labels or LabelFilter()
    result = feedback_service.compute(db, drives, p, labels)
    labeled = [d for d in drives if len(result.drives[d.id].frames)]
    if not labeled:
        raise Invalid(None, f"none of the chosen drives has labels{labels.which()} yet", code="empty_dataset")
    snap = DatasetSnapshot(
        project_id=project.id,
        name=name,
        params={
            "feedback": result.params,
            "feedback_setting": setting_info,
            "normalizers_deg": result.normalizers,
            "drive_ids": [d.id for d in labeled],
            "rounds": None if rounds is None else sorted(set(rounds)),
            "label_version": result.label_version,
            "fps": fps,
            "split": split,
            "labels": labels.as_params(),
        },
        normalizer_deg=result.normalizer_deg,
        n_frames=sum(len(result.drives[d.id].frames) for d in labeled),
        status="building",
        created_by=user.id,
    )
    sds = [
        SnapshotDrive(
            path=d.storage_prefix,
            id=d.id,
            name=d.name,
            frames=result.drives[d.id].frames,
            theta=result.drives[d.id].theta,
            correction_deg=result.drives[d.id].correction_deg,
            f=result.drives[d.id].f,
            theta_max_deg=d.theta_max_deg,
            n_frames=d.n_frames,
            meta={"has_images": d.has_images},
        )
        for d in labeled
    ]
    write = {
        "feedback_params": {**result.params, "normalizer_deg": result.normalizers},
        "normalizer_deg": result.normalizer_deg,
        "name": name,
        "fps": fps,
        "split": split,
        "meta": {"project_id": project.id, "label_version": result.label_version, "setting": setting_info},
    }
    return _Plan(snap=snap, drives=sds, write=write)


def _insert(db: Session, snap: DatasetSnapshot) -> None:
    try:
        with db.begin_nested():
            db.add(snap)
            db.flush()
    except IntegrityError:
        raise Conflict(f"a dataset named {snap.name!r} already exists in this project") from None
    snap.storage_prefix = snapshot_prefix(snap.id)


def _write_files(storage: Storage, plan: _Plan) -> None:
    snap = plan.snap
    with tempfile.TemporaryDirectory(prefix="backseat-snapshot-") as tmp:
        out = write_snapshot(Path(tmp), plan.drives, **plan.write, snapshot_id=snap.id)
        try:
            storage.put_dir(out, snap.storage_prefix)
        except BaseException:
            if storage.exists(snap.storage_prefix):
                storage.delete(snap.storage_prefix)
            raise


def create_snapshot(
    db: Session,
    storage: Storage,
    *,
    project: Project,
    user: User,
    name: str,
    drive_ids: Sequence[int] | None,
    setting_name: str,
    setting_version: int | None,
    params: dict[str, Any] | None,
    fps: float | None,
    split: dict[str, Any],
    labels: LabelFilter | None = None,
    rounds: Sequence[int] | None = None,
) -> DatasetSnapshot:
    """The snapshot in the caller's transaction (which the caller commits)."""
    plan = _plan(
        db,
        project=project,
        user=user,
        name=name,
        drive_ids=drive_ids,
        setting_name=setting_name,
        setting_version=setting_version,
        params=params,
        fps=fps,
        split=split,
        labels=labels,
        rounds=rounds,
    )
    _insert(db, plan.snap)
    _write_files(storage, plan)
    plan.snap.status = "ready"
    return plan.snap


def create_snapshot_in_steps(
    engine: Engine,
    storage: Storage,
    *,
    project_id: int,
    user_id: int,
    name: str,
    drive_ids: Sequence[int] | None,
    setting_name: str,
    setting_version: int | None,
    params: dict[str, Any] | None,
    fps: float | None,
    split: dict[str, Any],
    labels: LabelFilter | None = None,
    rounds: Sequence[int] | None = None,
) -> int:
    """:func:`create_snapshot` in short transactions of its own (see the module's
    docstring): the caller holds no transaction. Returns the snapshot's id."""
    with session_factory(engine, write=False)() as db:
        project = db.get(Project, project_id)
        user = db.get(User, user_id)
        assert project is not None and user is not None
        plan = _plan(
            db,
            project=project,
            user=user,
            name=name,
            drive_ids=drive_ids,
            setting_name=setting_name,
            setting_version=setting_version,
            params=params,
            fps=fps,
            split=split,
            labels=labels,
            rounds=rounds,
        )
    snap = plan.snap
    factory = session_factory(engine, write=True)
    with factory() as db, db.begin():
        _insert(db, snap)
    try:
        _write_files(storage, plan)
        with factory() as db, db.begin():
            row = db.get(DatasetSnapshot, snap.id)
            assert row is not None
            row.status = "ready"
    except BaseException:
        with factory() as db, db.begin():
            row = db.get(DatasetSnapshot, snap.id)
            if row is not None:
                db.delete(row)
        raise
    return snap.id
