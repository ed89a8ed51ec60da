"""Feedback histograms: of the feedback frozen in a dataset snapshot, and of the feedback a
snapshot of some drives would have (before making it)."""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import DatasetSnapshot, Drive, Project
from backend.schemas.dashboard import DriveFeedbackShare, FeedbackHistogramPublic
from backend.services import feedback as feedback_service
from backend.services import labels as label_service
from backend.storage import Storage
from backseat.feedback import feedback_summary
from backseat.snapshot import FEEDBACK_NPZ


def _share(drive_id: int | None, name: str, f: np.ndarray) -> DriveFeedbackShare:
    s = feedback_summary(f)
    return DriveFeedbackShare(
        drive_id=drive_id, name=name, n=len(f), positive=s["positive"], negative=s["negative"]
    )


def _histogram(
    parts: Sequence[np.ndarray],
    *,
    per_drive: list[DriveFeedbackShare],
    normalizer_deg: float | None,
    bins: int = 40,
) -> FeedbackHistogramPublic:
    """Counts of the drives' feedback ``parts`` together in ``bins`` equal bins over [-1, 1],
    and the shares of positive, negative and zero feedback."""
    arr = np.concatenate(parts) if parts else np.zeros(0)
    arr = np.asarray(arr, dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    counts, edges = np.histogram(np.clip(arr, -1, 1), bins=bins, range=(-1.0, 1.0))
    s = feedback_summary(arr)
    return FeedbackHistogramPublic(
        edges=[float(e) for e in edges],
        counts=[int(c) for c in counts],
        n=len(arr),
        positive=s["positive"],
        negative=s["negative"],
        zero=s["zero"],
        mean=s["mean"],
        per_drive=per_drive,
        normalizer_deg=normalizer_deg,
    )


def snapshot_histogram(storage: Storage, snap: DatasetSnapshot, *, bins: int = 40) -> FeedbackHistogramPublic:
    """The histogram of the feedback frozen in the snapshot's files, overall and per drive."""
    prefix = snap.storage_prefix.rstrip("/")
    data = storage.read_bytes(f"{prefix}/{FEEDBACK_NPZ}")
    meta = json.loads(storage.read_bytes(f"{prefix}/snapshot.json"))
    keys = {d["key"]: d for d in meta.get("drives", [])}
    parts, per_drive = [], []
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        for key, d in keys.items():
            f = np.asarray(z[f"{key}.f"], dtype=np.float64)
            parts.append(f)
            per_drive.append(_share(d.get("id"), d.get("name") or key, f))
    return _histogram(parts, per_drive=per_drive, normalizer_deg=snap.normalizer_deg, bins=bins)


def preview_histogram(
    db: Session,
    *,
    project: Project,
    drive_ids: Sequence[int] | None,
    params: dict[str, Any],
    bins: int = 40,
    labels: label_service.LabelFilter | None = None,
) -> FeedbackHistogramPublic:
    """The histogram a snapshot of these drives under these feedback parameters (and label
    selection) would have."""
    q = select(Drive).where(Drive.project_id == project.id, Drive.deleted_at.is_(None)).order_by(Drive.id)
    if drive_ids is not None:
        q = q.where(Drive.id.in_(list(drive_ids) or [-1]))
    drives = list(db.scalars(q))
    res = feedback_service.compute(db, drives, params, labels)
    parts, per_drive = [], []
    for d in drives:
        f = res.drives[d.id].f
        if not len(f):
            continue
        parts.append(f)
        per_drive.append(_share(d.id, d.name, f))
    return _histogram(parts, per_drive=per_drive, normalizer_deg=res.normalizer_deg, bins=bins)
