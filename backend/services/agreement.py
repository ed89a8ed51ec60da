"""Agreement between the annotators of one drive: per pair of annotators (the core's
:func:`backseat.feedback.disagreement` on the frames both labeled) and along the drive's
timeline. Keyword-only functions over the ORM that know nothing about HTTP."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from sqlalchemy import Select, select
from sqlalchemy.orm import Session

from backend.db import fetch_tuples
from backend.models import Correction, Drive, User
from backend.schemas.dashboard import AgreementPair, AgreementPublic, AgreementTimeline
from backend.services import feedback as feedback_service
from backseat.feedback import FeedbackError, compute_feedback, disagreement

METRICS = (
    "pearson_r",
    "pearson_r_outside_eps",
    "feedback_sign_agreement",
    "direction_agreement",
    "mean_abs_diff_deg",
)
"""The pair metrics of :func:`backseat.feedback.disagreement` the dashboard shows."""


def _numbers(db: Session, stmt: Select[Any], width: int, dtype: Any = np.float64) -> np.ndarray:
    """The rows of a select of ``width`` numeric columns as an (n, width) array: read from
    the driver's cursor (no Row objects) and flattened into numpy in one pass."""
    rows = fetch_tuples(db, stmt)
    flat = np.fromiter(itertools.chain.from_iterable(rows), dtype=dtype, count=width * len(rows))
    return flat.reshape(len(rows), width)


def _bin_edges(n: int, max_points: int) -> np.ndarray:
    return np.unique(np.linspace(0, n, min(n, max_points) + 1).round().astype(int))


def _bin_means(values: np.ndarray, edges: np.ndarray) -> list[list[float | None]]:
    """Per row of ``values`` (rows, n): the mean of each bin [edges[k], edges[k+1]) over its
    non-NaN values, None where it has none. ``edges`` strictly increasing, the last one <= n."""
    rows = np.atleast_2d(values)
    if len(edges) < 2:
        return [[] for _ in rows]
    part = rows[:, : edges[-1]]
    ok = ~np.isnan(part)
    sums = np.add.reduceat(np.where(ok, part, 0.0), edges[:-1], axis=1)
    counts = np.add.reduceat(ok.astype(np.int64), edges[:-1], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = sums / counts
    return [
        [m if c else None for m, c in zip(mr, cr, strict=True)]
        for mr, cr in zip(means.tolist(), counts.tolist(), strict=True)
    ]


def _current_labels(db: Session, drive: Drive) -> tuple[list[int], np.ndarray]:
    """The drive's current labels: annotator ids (ascending) and their corrections in
    degrees, (annotators, n_frames), NaN where an annotator has no label."""
    rows = _numbers(
        db,
        select(Correction.user_id, Correction.frame_index, Correction.c_deg).where(
            Correction.drive_id == drive.id, Correction.current.is_(True)
        ),
        3,
    )
    users, row = np.unique(rows[:, 0].astype(np.int64), return_inverse=True)
    stack = np.full((len(users), drive.n_frames), np.nan)
    stack[row, rows[:, 1].astype(np.intp)] = rows[:, 2]
    return [int(u) for u in users], stack


def drive_agreement(
    db: Session, *, drive: Drive, params: dict[str, Any], max_points: int = 600
) -> AgreementPublic:
    """Agreement between every pair of annotators of the drive (on the frames both labeled):
    Pearson r of c, share of frames with the same feedback sign, mean |c_a - c_b|; and the
    timeline (binned to at most ``max_points``): each annotator's mean c, the spread (std
    over annotators) and the share of frames whose feedback signs differ."""
    p = feedback_service.check_params(params)
    eps, normalize = float(p["eps_deg"]), p["normalize"]
    users, stack = _current_labels(db, drive)
    t, theta = feedback_service.drive_telemetry(db, drive.id)
    names: dict[int, str] = {}
    synthetic: list[str] = []
    for uid, name, settings in db.execute(
        select(User.id, User.username, User.settings).where(User.id.in_(users or [-1]))
    ):
        names[uid] = name
        if (settings or {}).get("synthetic"):
            synthetic.append(name)
    labeled = ~np.isnan(stack)
    pairs = []
    for i, ua in enumerate(users):
        for j in range(i + 1, len(users)):
            both = labeled[i] & labeled[j]
            metrics: dict[str, float | None] = dict.fromkeys(METRICS)
            if both.sum() >= 2:
                two = stack[[i, j]]
                try:
                    rep = disagreement(two, theta=theta, eps_deg=eps, normalize=normalize)
                except FeedbackError:
                    rep = disagreement(two, eps_deg=eps)
                metrics = {m: rep.get(m) for m in METRICS}
            pairs.append(
                AgreementPair(
                    a=names.get(ua, "?"), b=names.get(users[j], "?"), n_frames=int(both.sum()), **metrics
                )
            )
    n = drive.n_frames
    edges = _bin_edges(n, max_points) if n else np.zeros(1, dtype=int)
    timeline = AgreementTimeline(
        t=[float(t[lo]) if lo < len(t) else 0.0 for lo in edges[:-1]],
        frame=[int(lo) for lo in edges[:-1]],
        c_deg=dict(zip((names.get(u, "?") for u in users), _bin_means(stack, edges), strict=True)),
        spread_deg=[],
        sign_disagreement=[],
    )
    if len(users) >= 2:
        multi = labeled.sum(axis=0) >= 2
        spread = np.full(n, np.nan)
        spread[multi] = np.nanstd(stack[:, multi], axis=0)
        signs = np.full(stack.shape, np.nan)
        for k in range(len(users)):
            lab = labeled[k]
            if lab.any():
                try:
                    fk = compute_feedback(theta[lab], stack[k][lab], eps_deg=eps, normalize=normalize)
                except FeedbackError:
                    continue
                signs[k, lab] = np.sign(np.asarray(fk, dtype=np.float64))
        differ = np.full(n, np.nan)
        s = signs[:, multi]
        lo_ = np.nanmin(s, axis=0) if s.size else np.zeros(0)
        hi_ = np.nanmax(s, axis=0) if s.size else np.zeros(0)
        differ[multi] = (lo_ != hi_).astype(np.float64)
        timeline.spread_deg, timeline.sign_disagreement = _bin_means(np.stack([spread, differ]), edges)
    return AgreementPublic(
        drive_id=drive.id,
        name=drive.name,
        n_frames=n,
        annotators=[names.get(u, "?") for u in users],
        synthetic=sorted(synthetic),
        params={"eps_deg": eps, "normalize": normalize},
        pairs=pairs,
        timeline=timeline,
    )
