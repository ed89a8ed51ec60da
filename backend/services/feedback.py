"""Feedback from stored corrections, computed by the core's
:func:`backseat.feedback.compute_feedback`, under a project's named, versioned settings.

Parameters: ``eps_deg``; ``normalize`` (``"max"``: the largest |c| in the scope,
``"authors"``, or a fixed number of degrees); ``scope`` (``dataset``: all the drives
computed together, ``drive``, ``annotator``); ``aggregate`` over annotators (``mean`` or
``median``). θ_max comes from each drive. With scope ``annotator`` each annotator's
feedback is computed with their own normalizer and the feedback values are aggregated;
otherwise corrections are aggregated first.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.errors import ApiError, not_found
from backend.models import Drive, FeedbackSetting, Frame, Project, User
from backend.services import labels as label_service
from backseat.feedback import FEEDBACK_VERSION, FeedbackError, aggregate_corrections, compute_feedback

DEFAULT_PARAMS: dict[str, Any] = {"eps_deg": 5.0, "normalize": "max", "scope": "dataset", "aggregate": "mean"}
DEFAULT_NAME = "default"


def check_params(params: dict[str, Any]) -> dict[str, Any]:
    p = {**DEFAULT_PARAMS, **params}
    errs = []
    if not isinstance(p["eps_deg"], int | float) or p["eps_deg"] < 0:
        errs.append({"field": "body.params.eps_deg", "message": "a number >= 0"})
    n = p["normalize"]
    if not (n in ("max", "authors") or (isinstance(n, int | float) and not isinstance(n, bool) and n > 0)):
        errs.append({"field": "body.params.normalize", "message": "'max', 'authors' or degrees > 0"})
    if p["scope"] not in ("dataset", "drive", "annotator"):
        errs.append({"field": "body.params.scope", "message": "'dataset', 'drive' or 'annotator'"})
    if p["aggregate"] not in ("mean", "median"):
        errs.append({"field": "body.params.aggregate", "message": "'mean' or 'median'"})
    unknown = set(p) - set(DEFAULT_PARAMS)
    if unknown:
        errs.append({"field": f"body.params.{sorted(unknown)[0]}", "message": "unknown parameter"})
    if errs:
        raise ApiError(422, "validation_error", f"{errs[0]['field']}: {errs[0]['message']}", details=errs)
    return p


def get_setting(
    db: Session, project: Project, name: str = DEFAULT_NAME, version: int | None = None
) -> FeedbackSetting:
    """The named setting (latest version unless given); ``default`` exists implicitly."""
    q = select(FeedbackSetting).where(FeedbackSetting.project_id == project.id, FeedbackSetting.name == name)
    if version is not None:
        q = q.where(FeedbackSetting.version == version)
    setting = db.scalar(q.order_by(FeedbackSetting.version.desc()).limit(1))
    if setting is None:
        if name == DEFAULT_NAME and version in (None, 0):
            return FeedbackSetting(
                project_id=project.id, name=DEFAULT_NAME, version=0, params=dict(DEFAULT_PARAMS)
            )
        raise not_found(f"feedback setting {name!r}" + (f" version {version}" if version else ""))
    return setting


def save_setting(
    db: Session, project: Project, *, name: str, params: dict[str, Any], user: User
) -> FeedbackSetting:
    """A new version of ``name`` (settings are never edited in place)."""
    p = check_params(params)
    last = db.scalar(
        select(func.max(FeedbackSetting.version)).where(
            FeedbackSetting.project_id == project.id, FeedbackSetting.name == name
        )
    )
    s = FeedbackSetting(
        project_id=project.id, name=name, version=(last or 0) + 1, params=p, created_by=user.id
    )
    db.add(s)
    db.flush()
    return s


@dataclass
class DriveFeedback:
    drive_id: int
    theta_max_deg: float
    n_frames: int
    frames: np.ndarray
    """(K,) labeled frame indices"""
    theta: np.ndarray
    correction_deg: np.ndarray
    """(K,) aggregated"""
    f: np.ndarray
    per_annotator: dict[int, np.ndarray] = field(default_factory=dict)
    """user id -> (n_frames,) degrees, NaN where unlabeled"""
    t: np.ndarray | None = None
    theta_all: np.ndarray | None = None


@dataclass
class FeedbackResult:
    params: dict[str, Any]
    normalizer_deg: float | None
    normalizers: dict[str, float]
    label_version: int
    drives: dict[int, DriveFeedback]


def drive_telemetry(db: Session, drive_id: int) -> tuple[np.ndarray, np.ndarray]:
    rows = db.execute(
        select(Frame.t, Frame.theta).where(Frame.drive_id == drive_id).order_by(Frame.index)
    ).all()
    # fromiter over the flattened tuples: np.asarray on a list of Row objects is ~50x slower
    flat = np.fromiter(itertools.chain.from_iterable(rows), dtype=np.float64, count=2 * len(rows))
    arr = flat.reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


def compute(db: Session, drives: Sequence[Drive], params: dict[str, Any]) -> FeedbackResult:
    p = check_params(params)
    ids = [d.id for d in drives]
    corr = label_service.current_corrections(db, ids)
    version = label_service.label_version(db, ids)
    per: dict[int, DriveFeedback] = {}
    th_parts, c_parts, g_parts, owners = [], [], [], []
    for d in drives:
        t, theta = drive_telemetry(db, d.id)
        ann = corr.get(d.id, {})
        stack = np.stack(list(ann.values())) if ann else np.full((1, d.n_frames), np.nan)
        agg = aggregate_corrections(stack, how=p["aggregate"])
        labeled = np.flatnonzero(~np.isnan(agg))
        per[d.id] = DriveFeedback(
            d.id,
            d.theta_max_deg,
            d.n_frames,
            labeled,
            theta[labeled],
            agg[labeled],
            np.zeros(len(labeled)),
            ann,
            t,
            theta,
        )
        if p["scope"] == "annotator":
            for u, arr in ann.items():
                idx = np.flatnonzero(~np.isnan(arr))
                th_parts.append(theta[idx])
                c_parts.append(arr[idx])
                g_parts.append(np.full(len(idx), u))
                owners.append((d.id, idx, u))
        else:
            th_parts.append(theta[labeled])
            c_parts.append(agg[labeled])
            g_parts.append(np.full(len(labeled), d.id))
            owners.append((d.id, labeled, 0))
    theta_all = np.concatenate(th_parts) if th_parts else np.zeros(0)
    c_all = np.concatenate(c_parts) if c_parts else np.zeros(0)
    groups = None if p["scope"] == "dataset" else (np.concatenate(g_parts) if g_parts else np.zeros(0))
    try:
        fb = compute_feedback(
            theta_all, c_all, eps_deg=float(p["eps_deg"]), normalize=p["normalize"], groups=groups
        )
    except FeedbackError as e:
        raise ApiError(422, "feedback_error", str(e)) from None
    pos = 0
    sums: dict[int, np.ndarray] = {}
    counts: dict[int, np.ndarray] = {}
    for drive_id, idx, _u in owners:
        vals = np.asarray(fb[pos : pos + len(idx)], dtype=np.float64)
        pos += len(idx)
        if p["scope"] == "annotator":
            df = per[drive_id]
            s = sums.setdefault(drive_id, np.zeros(df.n_frames))
            c = counts.setdefault(drive_id, np.zeros(df.n_frames))
            s[idx] += vals
            c[idx] += 1
        else:
            per[drive_id].f = vals
    if p["scope"] == "annotator":
        for drive_id, df in per.items():
            if drive_id in sums:
                full = sums[drive_id] / np.maximum(counts[drive_id], 1)
                df.f = full[df.frames]
    norms = {str(k): float(v) for k, v in fb.normalizer_deg.items()}
    scalar = max(norms.values()) if norms else None
    params_out = {**p, "feedback_version": FEEDBACK_VERSION, "core_params": fb.params}
    return FeedbackResult(params_out, scalar, norms, version, per)
