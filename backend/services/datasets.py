"""Dataset snapshots: freeze which drives, which label version and the feedback (with its
normalizer in degrees) into ``snapshots/<id>/`` (see :mod:`backseat.snapshot`)."""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.errors import ApiError
from backend.models import DatasetSnapshot, Drive, Project, User
from backend.services import feedback as feedback_service
from backend.services.labels import LabelFilter
from backend.services.rounds import drive_round
from backend.storage import Storage
from backseat.snapshot import SnapshotDrive, write_snapshot


def snapshot_prefix(snapshot_id: int) -> str:
    return f"snapshots/{snapshot_id}"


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
    q = select(Drive).where(Drive.project_id == project.id, Drive.deleted_at.is_(None)).order_by(Drive.id)
    if drive_ids is not None:
        q = q.where(Drive.id.in_(drive_ids))
    drives = list(db.scalars(q))
    if drive_ids is not None:
        missing = sorted(set(drive_ids) - {d.id for d in drives})
        if missing:
            raise ApiError(
                422,
                "validation_error",
                f"body.drive_ids: drive {missing[0]} is not a drive of project {project.name!r}",
                details=[{"field": "body.drive_ids", "message": f"unknown drives {missing}"}],
            )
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
        which = "" if labels.is_all() else " from the chosen annotators' passes"
        raise ApiError(422, "empty_dataset", f"none of the chosen drives has labels{which} yet")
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
    try:
        with db.begin_nested():
            db.add(snap)
            db.flush()
    except IntegrityError:
        raise ApiError(409, "conflict", f"a dataset named {name!r} already exists in this project") from None
    snap.storage_prefix = snapshot_prefix(snap.id)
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
    with tempfile.TemporaryDirectory(prefix="backseat-snapshot-") as tmp:
        out = write_snapshot(
            Path(tmp),
            sds,
            feedback_params={**result.params, "normalizer_deg": result.normalizers},
            normalizer_deg=result.normalizer_deg,
            name=name,
            fps=fps,
            split=split,
            meta={"project_id": project.id, "label_version": result.label_version, "setting": setting_info},
            snapshot_id=snap.id,
        )
        try:
            storage.put_dir(out, snap.storage_prefix)
        except BaseException:
            if storage.exists(snap.storage_prefix):
                storage.delete(snap.storage_prefix)
            raise
    snap.status = "ready"
    return snap
