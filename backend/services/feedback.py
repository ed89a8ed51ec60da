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
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import ValidationError
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.db import fetch_tuples
from backend.domain_errors import Invalid, NotFound
from backend.models import Drive, FeedbackSetting, Frame, Project, User
from backend.schemas.feedback import FeedbackParams
from backend.services import labels as label_service
from backseat.feedback import (
    AUTHORS_NORMALIZER_DEG,
    FEEDBACK_VERSION,
    FeedbackError,
    aggregate_corrections,
    compute_feedback,
)

DEFAULT_PARAMS: dict[str, Any] = FeedbackParams().model_dump()
DEFAULT_NAME = "default"


def check_params(params: dict[str, Any]) -> dict[str, Any]:
    """Stored or requested parameters, validated by the one model (backend.schemas.feedback.FeedbackParams)
    that also types the API; Invalid names each bad field (``params.<name>``)."""
    try:
        return FeedbackParams.model_validate(params).model_dump()
    except ValidationError as e:
        by_field: dict[str, str] = {}
        for err in e.errors():  # one message per field (a union reports each branch)
            by_field.setdefault("params." + str(err["loc"][0]), err["msg"])
        problems = list(by_field.items())
        raise Invalid(*problems[0], more=problems[1:]) from None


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
        raise NotFound(
            f"feedback setting {name!r}" + (f" version {version}" if version else "") + " not found"
        )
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
    rows = fetch_tuples(
        db, select(Frame.t, Frame.theta).where(Frame.drive_id == drive_id).order_by(Frame.index)
    )
    flat = np.fromiter(itertools.chain.from_iterable(rows), dtype=np.float64, count=2 * len(rows))
    arr = flat.reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


def _load(db: Session, d: Drive, p: dict[str, Any], ann: dict[int, np.ndarray]) -> DriveFeedback:
    """A drive's telemetry and aggregated corrections (its feedback not computed yet)."""
    t, theta = drive_telemetry(db, d.id)
    stack = np.stack(list(ann.values())) if ann else np.full((1, d.n_frames), np.nan)
    agg = aggregate_corrections(stack, how=p["aggregate"])
    labeled = np.flatnonzero(~np.isnan(agg))
    return DriveFeedback(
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


def _parts(df: DriveFeedback, p: dict[str, Any]) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The drive's frames by normalization group: (group, frame indices, corrections in degrees).
    Scope ``annotator``: one part per annotator, over that annotator's own labels."""
    assert df.theta_all is not None
    if p["scope"] == "annotator":
        out = []
        for u, arr in df.per_annotator.items():
            idx = np.flatnonzero(~np.isnan(arr))
            out.append((str(u), idx, arr[idx]))
        return out
    return [("*" if p["scope"] == "dataset" else str(df.drive_id), df.frames, df.correction_deg)]


def _feedback(theta: np.ndarray, c: np.ndarray, p: dict[str, Any], normalize: Any) -> np.ndarray:
    try:
        return np.asarray(compute_feedback(theta, c, eps_deg=float(p["eps_deg"]), normalize=normalize))
    except FeedbackError as e:
        raise Invalid(None, str(e), code="feedback_error") from None


def _scan(df: DriveFeedback, p: dict[str, Any], maxima: dict[str, float]) -> None:
    """Pass 1: each group's largest |c| so far (the "max" normalizer), and the drive's inputs
    checked (θ in [-1, 1]) while the request can still answer 422."""
    assert df.theta_all is not None
    for group, idx, c in _parts(df, p):
        _feedback(df.theta_all[idx], c, p, p["normalize"])
        if len(c):
            maxima[group] = max(maxima.get(group, 0.0), float(np.abs(c).max()))


def _apply(df: DriveFeedback, p: dict[str, Any], normalizers: dict[str, float]) -> None:
    """Pass 2: the drive's feedback with the frozen normalizers (the same values as one call
    of compute_feedback over every drive at once: with the group maximum as a fixed
    normalizer the rule gives the same f, and an all-zero group any positive one)."""
    assert df.theta_all is not None
    sums = np.zeros(df.n_frames)
    counts = np.zeros(df.n_frames)
    for group, idx, c in _parts(df, p):
        norm = p["normalize"] if p["normalize"] != "max" else (normalizers.get(group) or 1.0)
        vals = _feedback(df.theta_all[idx], c, p, norm)
        if p["scope"] != "annotator":
            df.f = vals
            return
        sums[idx] += vals
        counts[idx] += 1
    df.f = (sums / np.maximum(counts, 1))[df.frames]  # annotator scope: the mean of their f


def _normalizers(p: dict[str, Any], maxima: dict[str, float]) -> dict[str, float]:
    if p["normalize"] == "max":
        return maxima or ({"*": 0.0} if p["scope"] == "dataset" else {})
    fixed = AUTHORS_NORMALIZER_DEG if p["normalize"] == "authors" else float(p["normalize"])
    return {g: fixed for g in maxima} or ({"*": fixed} if p["scope"] == "dataset" else {})


def _result_params(p: dict[str, Any]) -> dict[str, Any]:
    core = compute_feedback(np.zeros(0), np.zeros(0), eps_deg=float(p["eps_deg"]), normalize=p["normalize"])
    return {
        **p,
        "feedback_version": FEEDBACK_VERSION,
        "core_params": {**core.params, "grouped": p["scope"] != "dataset"},
    }


def compute(
    db: Session,
    drives: Sequence[Drive],
    params: dict[str, Any],
    labels: label_service.LabelFilter | None = None,
) -> FeedbackResult:
    """Feedback of these drives, all held in memory (snapshots, previews, per-frame reads);
    ``labels``: only some annotators' or reviewed passes' labels."""
    p = check_params(params)
    ids = [d.id for d in drives]
    corr = label_service.current_corrections(db, ids, labels)
    version = label_service.label_version(db, ids)
    per = {d.id: _load(db, d, p, corr.get(d.id, {})) for d in drives}
    maxima: dict[str, float] = {}
    for df in per.values():
        _scan(df, p, maxima)
    norms = _normalizers(p, maxima)
    for df in per.values():
        _apply(df, p, norms)
    scalar = max(norms.values()) if norms else None
    return FeedbackResult(_result_params(p), scalar, norms, version, per)


def stream(
    db: Session, drives: Sequence[Drive], params: dict[str, Any]
) -> tuple[FeedbackResult, Callable[[Session], Iterator[DriveFeedback]]]:
    """Feedback one drive at a time, for exports of any size in constant memory.

    Pass 1 (now, with ``db``) reads each drive once to freeze the normalizers and check the
    inputs; the returned function is pass 2: given a session (a streamed response outlives
    the request's), it reads each drive again and yields its feedback. The result's
    ``drives`` is empty."""
    p = check_params(params)
    ids = [d.id for d in drives]
    version = label_service.label_version(db, ids)
    maxima: dict[str, float] = {}
    for d in drives:
        _scan(_load(db, d, p, label_service.current_corrections(db, [d.id]).get(d.id, {})), p, maxima)
    norms = _normalizers(p, maxima)
    scalar = max(norms.values()) if norms else None
    result = FeedbackResult(_result_params(p), scalar, norms, version, {})
    drive_ids = list(ids)

    def per_drive(session: Session) -> Iterator[DriveFeedback]:
        for drive_id in drive_ids:
            d = session.get(Drive, drive_id)
            if d is None:
                continue  # deleted since pass 1
            df = _load(
                session, d, p, label_service.current_corrections(session, [drive_id]).get(drive_id, {})
            )
            _apply(df, p, norms)
            yield df

    return result, per_drive
