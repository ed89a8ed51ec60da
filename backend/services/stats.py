"""Numbers for the team dashboard: labeling progress per annotator and per drive, agreement
between annotators of the same drive, feedback histograms and the evaluation leaderboard.

Keyword-only functions over the ORM that know nothing about HTTP. The agreement metrics are
the core's :func:`backseat.feedback.disagreement` per pair of annotators."""

from __future__ import annotations

import io
import itertools
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
from sqlalchemy import BigInteger, ColumnElement, Select, cast, extract, func, select
from sqlalchemy.orm import Session

from backend.db import fetch_tuples
from backend.models import (
    Correction,
    DatasetSnapshot,
    Drive,
    DriveAssignment,
    EvalTrial,
    Evaluation,
    Job,
    JobStatus,
    LabelBatch,
    LabelingPass,
    Project,
    TrainedModel,
    User,
)
from backend.services import feedback as feedback_service
from backend.services import labels as label_service
from backend.services.synthetic import SOURCE as SYNTHETIC
from backend.storage import Storage
from backseat.feedback import FeedbackError, compute_feedback, disagreement, feedback_summary
from backseat.snapshot import FEEDBACK_NPZ

SESSION_GAP_S = 30 * 60
"""Label batches of one annotator closer than this belong to one labeling session."""


def _finite(x: float) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def frame_seconds(drive: Drive) -> float:
    """Seconds of drive per frame (the drive's own rate; 0 when unknown)."""
    if drive.n_frames <= 0:
        return 0.0
    if drive.duration_s > 0:
        return drive.duration_s / drive.n_frames
    return 1.0 / drive.fps if drive.fps > 0 else 0.0


# -- team progress -------------------------------------------------------------------------
def team_progress(db: Session, *, project: Project, session_gap_s: float = SESSION_GAP_S) -> dict[str, Any]:
    """Per annotator and per drive of the project: current labels, coverage, completed passes,
    assignments and labeling sessions.

    The current labels per (drive, annotator) are the sum of the passes' ``labeled_frames``
    (each stored batch keeps them: the frames whose current sample the pass holds), not a
    count over every sample; only drives with two or more annotators need the samples, for
    the frames at least one of them labeled."""
    drives = list(
        db.scalars(
            select(Drive).where(Drive.project_id == project.id, Drive.deleted_at.is_(None)).order_by(Drive.id)
        )
    )
    by_id = {d.id: d for d in drives}
    ids = list(by_id) or [-1]
    labeled = func.sum(LabelingPass.labeled_frames)
    per_user_drive = [
        (int(d), int(u), int(n))
        for d, u, n in db.execute(
            select(LabelingPass.drive_id, LabelingPass.user_id, labeled)
            .where(LabelingPass.drive_id.in_(ids))
            .group_by(LabelingPass.drive_id, LabelingPass.user_id)
            .having(labeled > 0)
            .order_by(LabelingPass.drive_id, LabelingPass.user_id)
        ).all()
    ]
    n_labelers = Counter(d for d, _, _ in per_user_drive)
    # one annotator: each of their current samples is another frame
    covered: dict[int, int] = {d: n for d, _, n in per_user_drive if n_labelers[d] == 1}
    shared = sorted(d for d, k in n_labelers.items() if k > 1)
    if shared:
        covered.update(
            (int(d), int(c))
            for d, c in db.execute(
                select(Correction.drive_id, func.count(func.distinct(Correction.frame_index)))
                .where(Correction.drive_id.in_(shared), Correction.current.is_(True))
                .group_by(Correction.drive_id)
            ).all()
        )
    completed = {
        (d, u)
        for d, u in db.execute(
            select(LabelingPass.drive_id, LabelingPass.user_id).where(
                LabelingPass.drive_id.in_(ids), LabelingPass.completed_at.is_not(None)
            )
        ).all()
    }
    assigned: dict[int, set[int]] = {}
    for d, u in db.execute(
        select(DriveAssignment.drive_id, DriveAssignment.user_id).where(DriveAssignment.drive_id.in_(ids))
    ).all():
        assigned.setdefault(d, set()).add(u)
    passes_of = {
        int(u): int(k)
        for u, k in db.execute(
            select(LabelingPass.user_id, func.count(LabelingPass.id))
            .where(LabelingPass.drive_id.in_(ids), LabelingPass.n_batches > 0)
            .group_by(LabelingPass.user_id)
        ).all()
    }
    user_ids = (
        {u for _, u, _ in per_user_drive}
        | {u for s in assigned.values() for u in s}
        | {u for _, u in completed}
        | set(passes_of)
    )
    names: dict[int, str] = {}
    synthetic: set[int] = set()  # the synthetic backseat driver's accounts (User.synthetic)
    for uid, name, settings in db.execute(
        select(User.id, User.username, User.settings).where(User.id.in_(user_ids or {-1}))
    ):
        names[uid] = name
        if (settings or {}).get("synthetic"):
            synthetic.add(uid)

    annotators: dict[int, dict[str, Any]] = {}

    def ann(u: int) -> dict[str, Any]:
        return annotators.setdefault(
            u,
            {
                "user_id": u,
                "username": names.get(u, "?"),
                "synthetic": u in synthetic,
                "labeled_frames": 0,
                "labeled_minutes": 0.0,
                "drives_labeled": 0,
                "drives_done": 0,
                "drives_assigned": 0,
                "sessions": 0,
                "passes": 0,
                "last_active": None,
            },
        )

    drive_rows: dict[int, dict[str, Any]] = {
        d.id: {
            "drive_id": d.id,
            "name": d.name,
            "n_frames": d.n_frames,
            "duration_s": d.duration_s,
            "covered_frames": int(covered.get(d.id, 0)),
            "coverage": (covered.get(d.id, 0) / d.n_frames) if d.n_frames else 0.0,
            "n_annotators": 0,
            "n_assigned": len(assigned.get(d.id, ())),
            "annotators": [],
        }
        for d in drives
    }
    for d_id, u, n in per_user_drive:
        d = by_id[d_id]
        a = ann(u)
        a["labeled_frames"] += n
        a["labeled_minutes"] += n * frame_seconds(d) / 60.0
        a["drives_labeled"] += 1
        done = (d_id, u) in completed
        row = drive_rows[d_id]
        row["n_annotators"] += 1
        row["annotators"].append(
            {
                "user_id": u,
                "username": names.get(u, "?"),
                "synthetic": u in synthetic,
                "labeled_frames": n,
                "fraction": n / d.n_frames if d.n_frames else 0.0,
                "completed": done,
            }
        )
    for members in assigned.values():
        for u in members:
            ann(u)["drives_assigned"] += 1
    # Done counts every completed drive, labeled or not (it was only those with labels, so an
    # admin who completed assigned drives read "0 / 0"); the table shows it out of assigned.
    for _d, u in completed:
        ann(u)["drives_done"] += 1
    for u, k in passes_of.items():
        ann(u)["passes"] = k

    sessions = label_sessions(db, drive_ids=list(by_id), drives=by_id, names=names, gap_s=session_gap_s)
    for s in sessions:
        a = ann(s["user_id"])
        a["sessions"] += 1
        if a["last_active"] is None or s["end"] > a["last_active"]:
            a["last_active"] = s["end"]
    for row in drive_rows.values():
        row["annotators"].sort(key=lambda r: r["username"])
    return {
        "project_id": project.id,
        "annotators": sorted(annotators.values(), key=lambda a: (-a["labeled_minutes"], a["username"])),
        "drives": list(drive_rows.values()),
        "sessions": sessions,
    }


def _numbers(db: Session, stmt: Select[Any], width: int, dtype: Any = np.float64) -> np.ndarray:
    """The rows of a select of ``width`` numeric columns as an (n, width) array: read from
    the driver's cursor (no Row objects) and flattened into numpy in one pass."""
    rows = fetch_tuples(db, stmt)
    flat = np.fromiter(itertools.chain.from_iterable(rows), dtype=dtype, count=width * len(rows))
    return flat.reshape(len(rows), width)


def _received_us(db: Session) -> tuple[Any, Any]:
    """The select column for label batches' receipt time and the function that turns the
    fetched values into int64 microseconds since 1970. SQLite hands back SQLAlchemy's stored
    text ('YYYY-MM-DD HH:MM:SS.ffffff', UTC), which numpy parses; PostgreSQL computes them."""
    if db.get_bind().dialect.name == "sqlite":
        return LabelBatch.received_at, lambda v: np.array(v, dtype="datetime64[us]").astype(np.int64)
    column = cast(extract("epoch", LabelBatch.received_at) * 1_000_000, BigInteger)
    return column, lambda v: np.array(v, dtype=np.int64)


def label_sessions(
    db: Session,
    *,
    drive_ids: Sequence[int],
    drives: dict[int, Drive],
    names: dict[int, str],
    gap_s: float = SESSION_GAP_S,
) -> list[dict[str, Any]]:
    """Each annotator's label batches, oldest first, split into sessions wherever two batches
    are more than ``gap_s`` apart. Minutes are the drive time the samples cover.

    The batches come back as four numbers each (pass, samples, id, receipt time in
    microseconds) and are ordered and split with numpy; only the first and last batch of
    each session are read as datetimes."""
    in_drives = LabelingPass.drive_id.in_(list(drive_ids) or [-1])
    passes = db.execute(
        select(LabelingPass.id, LabelingPass.user_id, LabelingPass.drive_id, LabelingPass.source)
        .where(in_drives)
        .order_by(LabelingPass.id)
    ).all()
    received, to_us = _received_us(db)
    rows = fetch_tuples(
        db,
        select(LabelBatch.pass_id, LabelBatch.n_samples, LabelBatch.id, received).where(
            LabelBatch.pass_id.in_(select(LabelingPass.id).where(in_drives))
        ),
    )
    if not rows or not passes:
        return []
    cols = list(zip(*rows, strict=True))
    pass_ids = np.array([p[0] for p in passes], dtype=np.int64)
    batch_pass = np.array(cols[0], dtype=np.int64)
    of_pass = np.minimum(np.searchsorted(pass_ids, batch_pass), len(pass_ids) - 1)
    # a pass created between the two reads (PostgreSQL reads committed rows per statement)
    # is left out, as if read a moment earlier
    seen = pass_ids[of_pass] == batch_pass
    of_pass = of_pass[seen]
    user = np.array([p[1] for p in passes], dtype=np.int64)[of_pass]
    drive = np.array([p[2] for p in passes], dtype=np.int64)[of_pass]
    imp = np.array([p[3] != "app" for p in passes], dtype=bool)[of_pass]
    synth = np.array([p[3] == SYNTHETIC for p in passes], dtype=bool)[of_pass]
    n, batch = np.array(cols[1], dtype=np.int64)[seen], np.array(cols[2], dtype=np.int64)[seen]
    at_us = to_us(cols[3])[seen]
    m = len(batch)
    if not m:
        return []
    # ORDER BY user, received_at, id
    order = np.lexsort((batch, at_us, user))
    user, drive, imp, synth, n, batch, at_us = (a[order] for a in (user, drive, imp, synth, n, batch, at_us))
    new = np.ones(m, dtype=bool)
    # the same test as timedelta.total_seconds() > gap_s (microseconds / 10**6, correctly rounded)
    new[1:] = (user[1:] != user[:-1]) | ((at_us[1:] - at_us[:-1]) / 1e6 > gap_s)
    first = np.flatnonzero(new)
    last = np.append(first[1:] - 1, m - 1)
    sid = np.cumsum(new) - 1
    samples = np.add.reduceat(n, first)
    drive_set, drive_of = np.unique(drive, return_inverse=True)
    fs = np.array([frame_seconds(drives[int(d)]) for d in drive_set])
    minutes = [0.0] * len(first)
    for k, x in zip(sid.tolist(), (n * fs[drive_of] / 60.0).tolist(), strict=True):
        minutes[k] += x  # summed in batch order, as one by one
    drive_lists: list[list[int]] = [[] for _ in first]
    _, first_of_pair = np.unique(sid * (int(drive.max()) + 1) + drive, return_index=True)
    for i in np.sort(first_of_pair).tolist():  # each session's drives in the order it first labeled them
        drive_lists[sid[i]].append(int(drive[i]))
    want = np.unique(np.concatenate([batch[first], batch[last]])).tolist()
    at: dict[int, Any] = {}
    for k in range(0, len(want), 500):
        at.update(
            db.execute(
                select(LabelBatch.id, LabelBatch.received_at).where(LabelBatch.id.in_(want[k : k + 500]))
            )
            .tuples()
            .all()
        )
    out = [
        {
            "user_id": int(user[i]),
            "username": names.get(int(user[i]), "?"),
            "start": at[int(batch[i])],
            "end": at[int(batch[j])],
            "samples": int(samples[k]),
            "labeled_minutes": minutes[k],
            "drive_ids": drive_lists[k],
            "imported": bool(imp[i]),
            "synthetic": bool(synth[i]),
        }
        for k, (i, j) in enumerate(zip(first.tolist(), last.tolist(), strict=True))
    ]
    out.sort(key=lambda s: s["start"])
    return out


# -- agreement -----------------------------------------------------------------------------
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
) -> dict[str, Any]:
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
            row: dict[str, Any] = {
                "a": names.get(ua, "?"),
                "b": names.get(users[j], "?"),
                "n_frames": int(both.sum()),
                "pearson_r": None,
                "pearson_r_outside_eps": None,
                "feedback_sign_agreement": None,
                "direction_agreement": None,
                "mean_abs_diff_deg": None,
            }
            if both.sum() >= 2:
                two = stack[[i, j]]
                try:
                    rep = disagreement(two, theta=theta, eps_deg=eps, normalize=normalize)
                except FeedbackError:
                    rep = disagreement(two, eps_deg=eps)
                for metric in (
                    "pearson_r",
                    "pearson_r_outside_eps",
                    "feedback_sign_agreement",
                    "direction_agreement",
                    "mean_abs_diff_deg",
                ):
                    row[metric] = _finite(rep.get(metric, float("nan")))
            pairs.append(row)
    n = drive.n_frames
    edges = _bin_edges(n, max_points) if n else np.zeros(1, dtype=int)
    timeline: dict[str, Any] = {
        "t": [float(t[lo]) if lo < len(t) else 0.0 for lo in edges[:-1]],
        "frame": [int(lo) for lo in edges[:-1]],
        "c_deg": dict(zip((names.get(u, "?") for u in users), _bin_means(stack, edges), strict=True)),
        "spread_deg": [],
        "sign_disagreement": [],
    }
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
        timeline["spread_deg"], timeline["sign_disagreement"] = _bin_means(np.stack([spread, differ]), edges)
    return {
        "drive_id": drive.id,
        "name": drive.name,
        "n_frames": n,
        "annotators": [names.get(u, "?") for u in users],
        "synthetic": sorted(synthetic),
        "params": {"eps_deg": eps, "normalize": normalize},
        "pairs": pairs,
        "timeline": timeline,
    }


# -- feedback histograms -------------------------------------------------------------------
def histogram(f: np.ndarray, *, bins: int = 40) -> dict[str, Any]:
    """Counts of f in ``bins`` equal bins over [-1, 1], and the shares of positive, negative
    and zero feedback."""
    arr = np.asarray(f, dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    counts, edges = np.histogram(np.clip(arr, -1, 1), bins=bins, range=(-1.0, 1.0))
    s = feedback_summary(arr)
    return {
        "edges": [float(e) for e in edges],
        "counts": [int(c) for c in counts],
        "n": len(arr),
        "positive": s["positive"],
        "negative": s["negative"],
        "zero": s["zero"],
        "mean": _finite(s["mean"]),
    }


def snapshot_histogram(storage: Storage, snap: DatasetSnapshot, *, bins: int = 40) -> dict[str, Any]:
    """The histogram of the feedback frozen in the snapshot's files, overall and per drive."""
    data = storage.read_bytes(f"{snap.storage_prefix.rstrip('/')}/{FEEDBACK_NPZ}")
    import json

    meta = json.loads(storage.read_bytes(f"{snap.storage_prefix.rstrip('/')}/snapshot.json"))
    keys = {d["key"]: d for d in meta.get("drives", [])}
    parts, per_drive = [], []
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        for key, d in keys.items():
            f = np.asarray(z[f"{key}.f"], dtype=np.float64)
            parts.append(f)
            s = feedback_summary(f)
            per_drive.append(
                {
                    "drive_id": d.get("id"),
                    "name": d.get("name") or key,
                    "n": len(f),
                    "positive": s["positive"],
                    "negative": s["negative"],
                }
            )
    out = histogram(np.concatenate(parts) if parts else np.zeros(0), bins=bins)
    out["per_drive"] = per_drive
    return out


def preview_histogram(
    db: Session,
    *,
    project: Project,
    drive_ids: Sequence[int] | None,
    params: dict[str, Any],
    bins: int = 40,
    labels: label_service.LabelFilter | None = None,
) -> dict[str, Any]:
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
        s = feedback_summary(f)
        per_drive.append(
            {
                "drive_id": d.id,
                "name": d.name,
                "n": len(f),
                "positive": s["positive"],
                "negative": s["negative"],
            }
        )
    out = histogram(np.concatenate(parts) if parts else np.zeros(0), bins=bins)
    out["per_drive"] = per_drive
    out["normalizer_deg"] = res.normalizer_deg
    return out


# -- leaderboard ---------------------------------------------------------------------------
CONFIG_KEYS = ("loss", "alpha", "threshold", "lr", "net", "epochs")
TRIAL_METRICS = ("time_lasted_s", "distance_m", "mean_abs_lateral_m", "interventions_per_km")


def _spread(values: Sequence[float]) -> dict[str, float] | None:
    v = np.asarray(values, dtype=np.float64)
    if not len(v):
        return None
    return {
        "mean": float(v.mean()),
        "std": float(v.std()),
        "min": float(v.min()),
        "max": float(v.max()),
        "n": len(v),
    }


def leaderboard(
    db: Session,
    *,
    simulator: str | None = None,
    track: str | None = None,
    scope: Sequence[ColumnElement[bool]] = (),
) -> dict[str, Any]:
    """Per model and track: every finished evaluation's trials pooled (mean, std, min, max of
    each metric), best mean time lasted first. ``groups`` pools the training runs (seeds) of
    the same configuration the paper's way: the spread of the runs' mean time lasted.
    ``scope``: filters on Evaluation (the projects the caller may see)."""
    q = (
        select(Evaluation, TrainedModel)
        .join(TrainedModel, TrainedModel.id == Evaluation.model_id)
        .outerjoin(Job, Job.id == Evaluation.job_id)
        .where((Evaluation.job_id.is_(None)) | (Job.status == JobStatus.succeeded))
        .where(*scope)
        .order_by(Evaluation.id)
    )
    if simulator:
        q = q.where(Evaluation.simulator == simulator)
    if track:
        q = q.where(Evaluation.track == track)
    pairs = db.execute(q).all()
    ev_ids = [e.id for e, _ in pairs] or [-1]
    trials: dict[int, list[EvalTrial]] = {}
    for tr in db.scalars(
        select(EvalTrial).where(EvalTrial.evaluation_id.in_(ev_ids)).order_by(EvalTrial.trial)
    ):
        trials.setdefault(tr.evaluation_id, []).append(tr)
    cells: dict[tuple[int, str, str], dict[str, Any]] = {}
    for ev, model in pairs:
        key = (model.id, ev.simulator, ev.track)
        cell = cells.get(key)
        if cell is None:
            cfg = model.config or {}
            final = (model.metrics or {}).get("final") or {}
            cell = cells[key] = {
                "model_id": model.id,
                "model_name": model.name,
                "job_id": model.job_id,
                "grid_id": model.grid_id,
                "snapshot_id": model.snapshot_id,
                "created_at": model.created_at,
                "config": {k: cfg.get(k) for k in (*CONFIG_KEYS, "seed")},
                "val_loss": _finite(final.get("val_loss", float("nan"))) if final else None,
                "cloning_error_deg": _finite(final.get("cloning_error_deg", float("nan"))) if final else None,
                "simulator": ev.simulator,
                "track": ev.track,
                "evaluation_ids": [],
                "_trials": [],
            }
        cell["evaluation_ids"].append(ev.id)
        cell["_trials"].extend(trials.get(ev.id, []))
    rows = []
    for cell in cells.values():
        ts: list[EvalTrial] = cell.pop("_trials")
        cell["n_trials"] = len(ts)
        cell["metrics"] = {m: _spread([getattr(t, m) for t in ts]) for m in TRIAL_METRICS}
        if ts:
            rows.append(cell)
    rows.sort(key=lambda r: (-(r["metrics"]["time_lasted_s"] or {}).get("mean", 0.0), r["model_id"]))
    groups: dict[tuple[Any, ...], dict[str, Any]] = {}
    for r in rows:
        cfg = r["config"]
        gkey = (r["simulator"], r["track"], *(str(cfg.get(k)) for k in CONFIG_KEYS))
        g = groups.setdefault(
            gkey,
            {
                "simulator": r["simulator"],
                "track": r["track"],
                "config": {k: cfg.get(k) for k in CONFIG_KEYS},
                "model_ids": [],
                "_means": [],
            },
        )
        g["model_ids"].append(r["model_id"])
        g["_means"].append(r["metrics"]["time_lasted_s"]["mean"])
    group_rows = []
    for g in groups.values():
        g["time_lasted_s_over_runs"] = _spread(g.pop("_means"))
        group_rows.append(g)
    group_rows.sort(key=lambda g: -g["time_lasted_s_over_runs"]["mean"])
    tracks = sorted({f"{r['simulator']}/{r['track']}" for r in rows})
    return {"rows": rows, "groups": group_rows, "tracks": tracks}
