"""Labeling progress of a project: per annotator and per drive, and the labeling sessions
(sittings) they come from. Keyword-only functions over the ORM that know nothing about HTTP."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
from sqlalchemy import BigInteger, cast, extract, func, select
from sqlalchemy.orm import Session

from backend.db import fetch_tuples
from backend.models import Correction, Drive, DriveAssignment, LabelBatch, LabelingPass, Project, User
from backend.schemas.dashboard import (
    AnnotatorProgress,
    DriveAnnotator,
    DriveProgress,
    LabelSession,
    TeamPublic,
)
from backend.services.synthetic import SOURCE as SYNTHETIC

SESSION_GAP_S = 30 * 60
"""Label batches of one annotator closer than this belong to one labeling session."""


def frame_seconds(drive: Drive) -> float:
    """Seconds of drive per frame (the drive's own rate; 0 when unknown)."""
    if drive.n_frames <= 0:
        return 0.0
    if drive.duration_s > 0:
        return drive.duration_s / drive.n_frames
    return 1.0 / drive.fps if drive.fps > 0 else 0.0


def team_progress(db: Session, *, project: Project, session_gap_s: float = SESSION_GAP_S) -> TeamPublic:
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
    synthetic: set[int] = {  # the synthetic backseat driver's accounts: their coverage is apart
        int(u)
        for u in db.scalars(
            select(LabelingPass.user_id)
            .where(LabelingPass.drive_id.in_(ids), LabelingPass.source == SYNTHETIC)
            .distinct()
        )
    }
    covered = _covered(db, [(d, u, n) for d, u, n in per_user_drive if u not in synthetic], people=True)
    covered_synthetic = _covered(
        db, [(d, u, n) for d, u, n in per_user_drive if u in synthetic], people=False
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
    along = drive_along_by_user(db, drives)
    user_ids = (
        {u for _, u, _ in per_user_drive}
        | {u for s in assigned.values() for u in s}
        | {u for _, u in completed}
        | set(passes_of)
        | set(along)
    )
    names: dict[int, str] = {}
    for uid, name, settings in db.execute(
        select(User.id, User.username, User.settings).where(User.id.in_(user_ids or {-1}))
    ):
        names[uid] = name
        if (settings or {}).get("synthetic"):
            synthetic.add(uid)

    annotators: dict[int, AnnotatorProgress] = {}

    def ann(u: int) -> AnnotatorProgress:
        if u not in annotators:
            annotators[u] = AnnotatorProgress(
                user_id=u,
                username=names.get(u, "?"),
                synthetic=u in synthetic,
                labeled_frames=0,
                labeled_minutes=0.0,
                drives_labeled=0,
                drives_done=0,
                drives_assigned=0,
                sessions=0,
                passes=0,
                last_active=None,
            )
        return annotators[u]

    drive_rows = {
        d.id: DriveProgress(
            drive_id=d.id,
            name=d.name,
            n_frames=d.n_frames,
            duration_s=d.duration_s,
            covered_frames=int(covered.get(d.id, 0)),
            coverage=(covered.get(d.id, 0) / d.n_frames) if d.n_frames else 0.0,
            synthetic_covered_frames=int(covered_synthetic.get(d.id, 0)),
            synthetic_coverage=(covered_synthetic.get(d.id, 0) / d.n_frames) if d.n_frames else 0.0,
            n_annotators=0,
            n_assigned=len(assigned.get(d.id, ())),
            annotators=[],
        )
        for d in drives
    }
    for d_id, u, n in per_user_drive:
        d = by_id[d_id]
        a = ann(u)
        a.labeled_frames += n
        a.labeled_minutes += n * frame_seconds(d) / 60.0
        a.drives_labeled += 1
        row = drive_rows[d_id]
        row.n_annotators += 1
        row.annotators.append(
            DriveAnnotator(
                user_id=u,
                username=names.get(u, "?"),
                synthetic=u in synthetic,
                labeled_frames=n,
                fraction=n / d.n_frames if d.n_frames else 0.0,
                completed=(d_id, u) in completed,
            )
        )
    for members in assigned.values():
        for u in members:
            ann(u).drives_assigned += 1
    # Done counts every completed drive, labeled or not (it was only those with labels, so an
    # admin who completed assigned drives read "0 / 0"); the table shows it out of assigned.
    for _d, u in completed:
        ann(u).drives_done += 1
    for u, k in passes_of.items():
        ann(u).passes = k
    for u, (n_along, takeovers, engaged_s) in along.items():
        a = ann(u)
        a.drive_alongs, a.takeovers, a.engaged_minutes = n_along, takeovers, engaged_s / 60.0

    sessions = label_sessions(db, drive_ids=list(by_id), drives=by_id, names=names, gap_s=session_gap_s)
    for s in sessions:
        a = ann(s.user_id)
        a.sessions += 1
        if a.last_active is None or s.end > a.last_active:
            a.last_active = s.end
    for row in drive_rows.values():
        row.annotators.sort(key=lambda r: r.username)
    return TeamPublic(
        project_id=project.id,
        annotators=sorted(annotators.values(), key=lambda a: (-a.labeled_minutes, a.username)),
        drives=list(drive_rows.values()),
        sessions=sessions,
    )


def drive_along_by_user(db: Session, drives: Sequence[Drive]) -> dict[int, tuple[int, int, float]]:
    """Per user: the drive-alongs they drove (drives whose meta has ``drive_along``, by
    ``recorded_by``), their takeovers and their engaged seconds (the whole drive-along: a
    person watching is engaged too)."""
    per_name: dict[str, list[float]] = {}
    for d in drives:
        meta = d.meta or {}
        entry, name = meta.get("drive_along"), meta.get("recorded_by")
        if not isinstance(entry, dict) or not isinstance(name, str):
            continue
        takeovers = entry.get("takeovers")
        engaged = entry.get("engaged_s")
        acc = per_name.setdefault(name, [0, 0, 0.0])
        acc[0] += 1
        acc[1] += takeovers if isinstance(takeovers, int) and not isinstance(takeovers, bool) else 0
        acc[2] += (
            float(engaged)
            if isinstance(engaged, int | float) and not isinstance(engaged, bool)
            else d.duration_s
        )
    if not per_name:
        return {}
    ids: dict[str, int] = {
        name: uid
        for name, uid in db.execute(select(User.username, User.id).where(User.username.in_(list(per_name))))
    }
    return {int(ids[n]): (int(a[0]), int(a[1]), float(a[2])) for n, a in per_name.items() if n in ids}


def _covered(db: Session, per_user_drive: list[tuple[int, int, int]], *, people: bool) -> dict[int, int]:
    """drive id -> frames labeled by at least one of these (drive, annotator, frames) rows'
    annotators: people's, or the synthetic driver's (``people=False``)."""
    n_labelers = Counter(d for d, _, _ in per_user_drive)
    # one annotator: each of their current samples is another frame
    covered: dict[int, int] = {d: n for d, _, n in per_user_drive if n_labelers[d] == 1}
    shared = sorted(d for d, k in n_labelers.items() if k > 1)
    if shared:
        synthetic = select(LabelingPass.id).where(LabelingPass.source == SYNTHETIC)
        of = Correction.pass_id.not_in(synthetic) if people else Correction.pass_id.in_(synthetic)
        covered.update(
            (int(d), int(c))
            for d, c in db.execute(
                select(Correction.drive_id, func.count(func.distinct(Correction.frame_index)))
                .where(Correction.drive_id.in_(shared), Correction.current.is_(True), of)
                .group_by(Correction.drive_id)
            ).all()
        )
    return covered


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
) -> list[LabelSession]:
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
        LabelSession(
            user_id=int(user[i]),
            username=names.get(int(user[i]), "?"),
            start=at[int(batch[i])],
            end=at[int(batch[j])],
            samples=int(samples[k]),
            labeled_minutes=minutes[k],
            drive_ids=drive_lists[k],
            imported=bool(imp[i]),
            synthetic=bool(synth[i]),
        )
        for k, (i, j) in enumerate(zip(first.tolist(), last.tolist(), strict=True))
    ]
    out.sort(key=lambda s: s.start)
    return out
