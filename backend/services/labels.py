"""Labeling passes and correction batches.

A batch is identified by (pass, client batch id) and ordered by its sequence number: a
retried batch (same id, same content) is stored once and answered with the original
result; the same id with other content, or a sequence number reused by another batch, is a
409. Samples are never deleted: for each (drive, annotator, frame) the newest sample by
(pass number, batch seq, position in batch) is ``current``, older ones stay as history,
so a batch that arrives late never overwrites a newer one.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import case, func, insert, or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.db import fetch_tuples
from backend.domain_errors import Conflict, Invalid, TooLarge
from backend.models import (
    Correction,
    Drive,
    LabelBatch,
    LabelEdit,
    LabelingPass,
    ReviewEvent,
    User,
    utcnow,
)
from backseat.feedback import DEFAULT_DEVICE_RANGE_DEG

MAX_BATCH_SAMPLES = 2000
TUPLES_PER_CONVERSION = 20_000
"""Fetched rows turned into an array per np.array call (each holds the GIL)."""
SYNTHETIC = "synthetic"
"""``LabelingPass.source`` of the synthetic backseat driver's passes (backend.services.synthetic)."""
_SEQ_BITS, _POS_BITS = 24, 16


def as_dict(rows: Any) -> dict[Any, Any]:
    """Two-column result rows as a dict."""
    return {r[0]: r[1] for r in rows}


def order_key(pass_number: int, seq: int, pos: int) -> int:
    return (pass_number << (_SEQ_BITS + _POS_BITS)) | (seq << _POS_BITS) | pos


def refuse_if_approved(db: Session, pass_ids: Sequence[int] | set[int], *, what: str) -> None:
    """409 when any of these passes is approved: approved work is locked until someone reopens
    it (:func:`reopen_pass`), which sends it back to review."""
    ids = sorted(set(pass_ids))
    if not ids:
        return
    row = db.execute(
        select(LabelingPass.id, LabelingPass.number, LabelingPass.drive_id)
        .where(LabelingPass.id.in_(ids), LabelingPass.review_status == "approved")
        .order_by(LabelingPass.id)
        .limit(1)
    ).first()
    if row is None:
        return
    pid, number, drive_id = row
    msg = (
        f"labeling pass {pid} (pass {number} of drive {drive_id}) is approved and locked: "
        f"{what} would change its labels. Reopen it first (Review > Reopen, or "
        f"POST /api/passes/{pid}/reopen); that sends it back to review"
    )
    raise Conflict(msg, field="pass_id", code="pass_approved", exact=True, summary=msg)


@dataclass
class Sample:
    frame: int
    c_deg: float
    client_t: float = 0.0


def create_pass(
    db: Session,
    *,
    drive: Drive,
    user: User,
    device: dict[str, Any] | None = None,
    range_deg: float | None = DEFAULT_DEVICE_RANGE_DEG,
    source: str = "app",
) -> LabelingPass:
    last = db.scalar(
        select(func.max(LabelingPass.number)).where(
            LabelingPass.drive_id == drive.id, LabelingPass.user_id == user.id
        )
    )
    lp = LabelingPass(
        drive_id=drive.id,
        user_id=user.id,
        number=(last or 0) + 1,
        device=device or {},
        range_deg=range_deg,
        source=source,
    )
    db.add(lp)
    db.flush()
    return lp


def _digest(samples: Sequence[Sample]) -> str:
    body = json.dumps([[s.frame, round(s.c_deg, 6), round(s.client_t, 6)] for s in samples])
    return hashlib.sha256(body.encode()).hexdigest()


def validate_samples(lp: LabelingPass, drive: Drive, samples: Sequence[Sample]) -> None:
    errors: list[tuple[str, str]] = []
    for k, s in enumerate(samples):
        if not 0 <= s.frame < drive.n_frames:
            errors.append((f"samples.{k}.frame", f"{s.frame} is not in [0, {drive.n_frames})"))
        if not math.isfinite(s.c_deg):
            errors.append((f"samples.{k}.c_deg", "must be a finite number"))
        elif lp.range_deg is not None and abs(s.c_deg) > lp.range_deg + 1e-9:
            errors.append(
                (f"samples.{k}.c_deg", f"{s.c_deg} is outside the declared device range ±{lp.range_deg}°")
            )
        if not math.isfinite(s.client_t):
            errors.append((f"samples.{k}.client_t", "must be a finite number"))
        if len(errors) >= 20:
            break
    if errors:
        raise Invalid(*errors[0], more=errors[1:])


def batch_result(
    db: Session, lp: LabelingPass, batch: LabelBatch, *, duplicate: bool, superseded: int = 0
) -> dict[str, Any]:
    last = lp.max_seq
    missing: list[int] = []
    if lp.n_batches != last + 1:  # a gap (seqs are unique per pass): name the first 100
        have = set(db.scalars(select(LabelBatch.seq).where(LabelBatch.pass_id == lp.id)))
        missing = [s for s in range(0, last) if s not in have][:100]
    return {
        "pass_id": lp.id,
        "batch_id": batch.client_batch_id,
        "seq": batch.seq,
        "accepted": batch.n_samples,
        "duplicate": duplicate,
        "superseded": superseded,
        "last_seq": last,
        "missing_seqs": missing,
        "received_at": batch.received_at,
        "pass_labeled_frames": lp.labeled_frames,
    }


def add_batch(
    db: Session,
    *,
    lp: LabelingPass,
    drive: Drive,
    client_batch_id: str,
    seq: int,
    samples: Sequence[Sample],
    validate: bool = True,
    take: int | None = None,
) -> dict[str, Any]:
    """Store one batch idempotently; returns the batch result (see module doc). ``take``: the
    client's id of the take (one press of play while recording) the batch belongs to."""
    if len(samples) > MAX_BATCH_SAMPLES:
        raise TooLarge(f"a batch holds at most {MAX_BATCH_SAMPLES} samples, got {len(samples)}")
    if not 0 <= seq < (1 << _SEQ_BITS):
        raise Invalid("seq", f"{seq} is not in [0, {1 << _SEQ_BITS})")
    digest = _digest(samples)
    # One annotator's batches are stored one at a time (two tabs, a retry racing its
    # original): which sample is current, and the pass counters, are read-modify-write.
    # SQLite's BEGIN IMMEDIATE already serializes writers, so only PostgreSQL takes a row lock.
    if db.get_bind().dialect.name != "sqlite":
        db.execute(select(User.id).where(User.id == lp.user_id).with_for_update())
    existing = db.scalar(
        select(LabelBatch).where(LabelBatch.pass_id == lp.id, LabelBatch.client_batch_id == client_batch_id)
    )
    if existing is not None:
        if existing.digest != digest or existing.seq != seq:
            raise Conflict(
                f"batch {client_batch_id!r} was already stored with different content or seq; "
                "send new samples under a new batch id",
                code="batch_conflict",
            )
        return batch_result(db, lp, existing, duplicate=True)
    refuse_if_approved(db, [lp.id], what=f"a batch of {len(samples)} samples")
    if validate:
        validate_samples(lp, drive, samples)
    batch = LabelBatch(
        pass_id=lp.id,
        client_batch_id=client_batch_id,
        seq=seq,
        n_samples=len(samples),
        digest=digest,
        take=take,
    )
    try:
        with db.begin_nested():
            db.add(batch)
            db.flush()
    except IntegrityError:
        # The unique (pass, seq) and (pass, batch id) constraints decide: a concurrent retry of
        # the same batch won the race (a duplicate), or another batch holds this seq.
        existing = db.scalar(
            select(LabelBatch).where(
                LabelBatch.pass_id == lp.id, LabelBatch.client_batch_id == client_batch_id
            )
        )
        if existing is None or existing.digest != digest:
            other = db.scalar(
                select(LabelBatch.client_batch_id).where(LabelBatch.pass_id == lp.id, LabelBatch.seq == seq)
            )
            raise Conflict(
                f"seq {seq} of pass {lp.id} was already used by batch {other!r}", code="seq_conflict"
            ) from None
        return batch_result(db, lp, existing, duplicate=True)

    superseded = _store(db, lp=lp, drive=drive, batch=batch, samples=samples)
    db.refresh(lp, ["n_batches", "max_seq", "labeled_frames"])
    return batch_result(db, lp, batch, duplicate=False, superseded=superseded)


def _store(
    db: Session, *, lp: LabelingPass, drive: Drive, batch: LabelBatch, samples: Sequence[Sample]
) -> int:
    """Insert the batch's samples, move ``current`` to the newest sample of each frame, and
    keep the pass counters; returns how many older current samples this batch superseded."""
    keys = [order_key(lp.number, batch.seq, k) for k in range(len(samples))]
    newest: dict[int, int] = {}  # frame -> key of its newest sample in this batch
    for s, key in zip(samples, keys, strict=True):
        newest[s.frame] = max(newest.get(s.frame, -1), key)
    frames = list(newest)
    current_old: dict[int, tuple[int, int, int]] = {}  # frame -> (id, key, pass) of its current sample
    for chunk in range(0, len(frames), 500):
        rows = db.execute(
            select(Correction.id, Correction.frame_index, Correction.order_key, Correction.pass_id).where(
                Correction.drive_id == drive.id,
                Correction.user_id == lp.user_id,
                Correction.current.is_(True),
                Correction.frame_index.in_(frames[chunk : chunk + 500]),
            )
        ).all()
        for cid, frame, key, pass_id in rows:
            current_old[frame] = (cid, key, pass_id)
    to_clear = []
    lost: dict[int, int] = {}  # other pass -> frames whose current sample moves to this pass
    gained = 0
    for frame, key in newest.items():
        old = current_old.get(frame)
        if old is not None and old[1] > key:
            newest[frame] = -1  # a newer sample already arrived: this batch is history only
            continue
        if old is None:
            gained += 1
        else:
            to_clear.append(old[0])
            if old[2] != lp.id:
                gained += 1
                lost[old[2]] = lost.get(old[2], 0) + 1
    # A newer pass supersedes an older one frame by frame: not an approved one's frames.
    refuse_if_approved(
        db, set(lost), what=f"a batch of pass {lp.id} relabeling {sum(lost.values())} of its frames"
    )
    if to_clear:
        db.execute(update(Correction).where(Correction.id.in_(to_clear)).values(current=False))
    if samples:
        db.execute(
            insert(Correction),
            [
                {
                    "batch_id": batch.id,
                    "pass_id": lp.id,
                    "drive_id": drive.id,
                    "user_id": lp.user_id,
                    "frame_index": s.frame,
                    "c_deg": float(s.c_deg),
                    "client_t": float(s.client_t),
                    "order_key": key,
                    "current": newest[s.frame] == key,
                }
                for s, key in zip(samples, keys, strict=True)
            ],
        )
    db.execute(
        update(LabelingPass)
        .where(LabelingPass.id == lp.id)
        .values(
            n_batches=LabelingPass.n_batches + 1,
            max_seq=case((LabelingPass.max_seq < batch.seq, batch.seq), else_=LabelingPass.max_seq),
            labeled_frames=LabelingPass.labeled_frames + gained,
        )
        .execution_options(synchronize_session=False)
    )
    for pass_id, n in lost.items():
        db.execute(
            update(LabelingPass)
            .where(LabelingPass.id == pass_id)
            .values(labeled_frames=LabelingPass.labeled_frames - n)
            .execution_options(synchronize_session=False)
        )
    return len(to_clear)


def import_labels(
    db: Session, *, drive: Drive, user: User, corrections_deg: np.ndarray, source: str = "import"
) -> LabelingPass:
    """Store a whole drive's labels (NaN = unlabeled) as one new pass without a range check
    (the authors' corrections exceed any gamepad range)."""
    lp = create_pass(db, drive=drive, user=user, device={"device": source}, range_deg=None, source=source)
    idx = np.flatnonzero(~np.isnan(corrections_deg))
    samples = [Sample(int(i), float(corrections_deg[i]), 0.0) for i in idx]
    for seq, start in enumerate(range(0, max(len(samples), 1), MAX_BATCH_SAMPLES)):
        part = samples[start : start + MAX_BATCH_SAMPLES]
        add_batch(
            db, lp=lp, drive=drive, client_batch_id=f"{source}-{seq}", seq=seq, samples=part, validate=False
        )
    lp.completed_at = utcnow()
    return lp


def current_corrections(
    db: Session, drive_ids: Sequence[int], labels: LabelFilter | None = None
) -> dict[int, dict[int, np.ndarray]]:
    """drive id -> {user id -> (n_frames,) degrees, NaN where that annotator has no label};
    ``labels``: only these annotators' / reviewed passes' labels."""
    out: dict[int, dict[int, np.ndarray]] = {}
    if not drive_ids:
        return out
    sizes = as_dict(db.execute(select(Drive.id, Drive.n_frames).where(Drive.id.in_(drive_ids))).all())
    rows = fetch_tuples(
        db,
        select(Correction.drive_id, Correction.user_id, Correction.frame_index, Correction.c_deg).where(
            Correction.drive_id.in_(drive_ids), Correction.current.is_(True), *_filter_clauses(labels)
        ),
    )
    if not rows:
        return out
    # converted a slice at a time: one np.array over a million tuples held the GIL ~2.5 s on a
    # loaded machine, and stalled every request of the API process meanwhile
    data = np.concatenate(
        [
            np.array(rows[k : k + TUPLES_PER_CONVERSION], dtype=np.float64).reshape(-1, 4)
            for k in range(0, len(rows), TUPLES_PER_CONVERSION)
        ]
    )
    keys = data[:, 0].astype(np.int64) * (1 << 32) + data[:, 1].astype(np.int64)
    uniq, inverse = np.unique(keys, return_inverse=True)
    for k, key in enumerate(uniq):
        d, u = int(key >> 32), int(key & 0xFFFFFFFF)
        sel = inverse == k
        arr = np.full(sizes[d], np.nan)
        arr[data[sel, 2].astype(np.int64)] = data[sel, 3]
        out.setdefault(d, {})[u] = arr
    return out


def label_version(db: Session, drive_ids: Sequence[int]) -> int:
    """A number that grows whenever a label of these drives changes: the newest sample id plus
    the newest edit id (an undo or clear stores no sample)."""
    if not drive_ids:
        return 0
    sample = db.scalar(select(func.max(Correction.id)).where(Correction.drive_id.in_(drive_ids))) or 0
    edit = db.scalar(select(func.max(LabelEdit.id)).where(LabelEdit.drive_id.in_(drive_ids))) or 0
    return int(sample) + int(edit)


def coverage(db: Session, drive: Drive) -> list[dict[str, Any]]:
    rows = db.execute(
        select(Correction.user_id, func.count(func.distinct(Correction.frame_index)))
        .where(Correction.drive_id == drive.id, Correction.current.is_(True))
        .group_by(Correction.user_id)
    ).all()
    done = as_dict(
        db.execute(
            select(LabelingPass.user_id, func.max(LabelingPass.completed_at))
            .where(LabelingPass.drive_id == drive.id)
            .group_by(LabelingPass.user_id)
        ).all()
    )
    names = as_dict(
        db.execute(select(User.id, User.username).where(User.id.in_([r[0] for r in rows] or [-1]))).all()
    )
    return [
        {
            "user_id": u,
            "username": names.get(u, "?"),
            "labeled_frames": int(n),
            "n_frames": drive.n_frames,
            "fraction": (n / drive.n_frames) if drive.n_frames else 0.0,
            "completed": done.get(u) is not None,
        }
        for u, n in rows
    ]


# --- review -----------------------------------------------------------------------------------

REVIEW_STATES = ("approved", "rejected")


def review_pass(db: Session, *, lp: LabelingPass, reviewer: User, status: str, comment: str) -> LabelingPass:
    """Approve or reject a completed pass. A rejected pass goes back to the annotator's queue
    with the comment; completing it (or a new pass) again submits it for review again."""
    if lp.completed_at is None:
        raise Conflict(f"labeling pass {lp.id} is not marked complete yet", code="not_completed")
    comment = comment.strip()
    if status == "rejected" and not comment:
        msg = "say what to fix when rejecting a pass"
        raise Invalid("comment", msg)
    lp.review_status = status
    lp.review_comment = comment
    lp.reviewed_by = reviewer.id
    lp.reviewed_at = utcnow()
    db.add(ReviewEvent(pass_id=lp.id, user_id=reviewer.id, action=status, comment=comment))
    return lp


def reopen_pass(db: Session, *, lp: LabelingPass, user: User, comment: str = "") -> LabelingPass:
    """Unlock an approved pass for editing: it goes back to review (pending), and the reopen
    is logged with who did it, so the pass's history shows every change made after it."""
    if lp.review_status != "approved":
        state = lp.review_status or ("pending review" if lp.completed_at else "not completed")
        raise Conflict(
            f"labeling pass {lp.id} is {state}, not approved: nothing to reopen", code="not_approved"
        )
    lp.review_status = None
    lp.review_comment = comment.strip()
    lp.reviewed_by = user.id
    lp.reviewed_at = utcnow()
    db.add(ReviewEvent(pass_id=lp.id, user_id=user.id, action="reopened", comment=comment.strip()))
    db.flush()
    return lp


def pass_history(db: Session, *, lp: LabelingPass) -> list[dict[str, Any]]:
    """What happened to a pass, oldest first: its review actions (who approved, rejected or
    reopened it), the label batches its annotator sent on the drive (consecutive batches of
    one pass as one entry) and their clears, reverts and undos. ``after_approval``: the
    change came after the pass was first approved."""
    events: list[dict[str, Any]] = []
    for review in db.scalars(
        select(ReviewEvent).where(ReviewEvent.pass_id == lp.id).order_by(ReviewEvent.id)
    ):
        events.append(
            {
                "at": review.created_at,
                "user_id": review.user_id,
                "kind": review.action,
                "pass_id": lp.id,
                "comment": review.comment,
            }
        )
    passes = as_dict(
        db.execute(
            select(LabelingPass.id, LabelingPass.number).where(
                LabelingPass.drive_id == lp.drive_id, LabelingPass.user_id == lp.user_id
            )
        ).all()
    )
    for b in db.scalars(
        select(LabelBatch)
        .where(LabelBatch.pass_id.in_(list(passes) or [-1]))
        .order_by(LabelBatch.received_at, LabelBatch.id)
    ):
        events.append(
            {
                "at": b.received_at,
                "until": b.received_at,
                "user_id": lp.user_id,
                "kind": "labels",
                "pass_id": b.pass_id,
                "samples": b.n_samples,
                "batches": 1,
            }
        )
    for edit in db.scalars(
        select(LabelEdit)
        .where(LabelEdit.drive_id == lp.drive_id, LabelEdit.user_id == lp.user_id)
        .order_by(LabelEdit.id)
    ):
        events.append(
            {
                "at": edit.created_at,
                "user_id": edit.user_id,
                "kind": edit.kind,
                "start": edit.start,
                "end": edit.end,
                "frames": int(edit.changes.get("frames", 0)),
            }
        )
    events.sort(key=lambda e: e["at"])  # stable: same-time events keep the order above
    merged: list[dict[str, Any]] = []
    for e in events:  # a run of one pass's batches with nothing else between is one entry
        prev = merged[-1] if merged else None
        if prev and e["kind"] == prev["kind"] == "labels" and e["pass_id"] == prev["pass_id"]:
            prev["samples"] += e["samples"]
            prev["batches"] += 1
            prev["until"] = e["until"]
        else:
            merged.append(e)
    events = merged
    approved_at = next((e["at"] for e in events if e["kind"] == "approved"), None)
    who = {e["user_id"] for e in events if e["user_id"] is not None}
    names = as_dict(db.execute(select(User.id, User.username).where(User.id.in_(who or {-1}))).all())
    for e in events:
        e["username"] = names.get(e["user_id"], "?") if e["user_id"] is not None else "(deleted)"
        e["pass_number"] = passes.get(e.get("pass_id"))
        e["after_approval"] = approved_at is not None and e["at"] > approved_at
    return events


@dataclass
class LabelFilter:
    """Which annotators' passes a snapshot (or its preview) takes labels from.

    ``annotator_ids``: None = every person; a list = those accounts (a synthetic one listed is
    taken). ``include_synthetic``: also the synthetic backseat driver's passes, which are left
    out by default so that a snapshot never mixes them in with people's labels unasked.
    ``review``: "all", "approved" (only approved passes) or "not_rejected"."""

    annotator_ids: list[int] | None = None
    review: str = "all"
    include_synthetic: bool = False

    def is_all(self) -> bool:
        return self.annotator_ids is None and self.review == "all" and self.include_synthetic

    def as_params(self) -> dict[str, Any]:
        return {
            "annotator_ids": self.annotator_ids,
            "review": self.review,
            "include_synthetic": self.include_synthetic,
        }

    def which(self) -> str:
        """What an empty selection left out, for the error that says so."""
        parts = []
        if self.annotator_ids is not None or self.review != "all":
            parts.append(" from the chosen annotators' passes")
        if not self.include_synthetic:
            parts.append(
                " from people (the synthetic backseat driver's labels are left out unless asked "
                "for: labels.include_synthetic, or tick the synthetic driver among the annotators)"
            )
        return "".join(parts)


def _filter_clauses(labels: LabelFilter | None) -> list[Any]:
    if labels is None or labels.is_all():
        return []
    out: list[Any] = []
    synthetic = select(LabelingPass.id).where(LabelingPass.source == SYNTHETIC)
    if labels.annotator_ids is not None:
        people = Correction.user_id.in_(labels.annotator_ids or [-1])
    else:
        people = Correction.pass_id.not_in(synthetic)
    out.append(or_(people, Correction.pass_id.in_(synthetic)) if labels.include_synthetic else people)
    if labels.review != "all":
        passes = select(LabelingPass.id)
        if labels.review == "approved":
            passes = passes.where(LabelingPass.review_status == "approved")
        else:
            passes = passes.where(
                (LabelingPass.review_status.is_(None)) | (LabelingPass.review_status != "rejected")
            )
        out.append(Correction.pass_id.in_(passes))
    return out


# --- undo and clear ---------------------------------------------------------------------------

EDIT_KINDS = ("revert", "clear")


def _recount(db: Session, pass_ids: set[int]) -> None:
    for pid in pass_ids:
        n = db.scalar(
            select(func.count(func.distinct(Correction.frame_index))).where(
                Correction.pass_id == pid, Correction.current.is_(True)
            )
        )
        db.execute(
            update(LabelingPass)
            .where(LabelingPass.id == pid)
            .values(labeled_frames=int(n or 0))
            .execution_options(synchronize_session=False)
        )


def _flip(db: Session, on: list[int], off: list[int]) -> set[int]:
    """Make ``on`` current and ``off`` history; returns the passes whose counters changed."""
    ids = on + off
    passes = set(db.scalars(select(Correction.pass_id).where(Correction.id.in_(ids or [-1])).distinct()))
    for part in range(0, len(off), 500):
        db.execute(update(Correction).where(Correction.id.in_(off[part : part + 500])).values(current=False))
    for part in range(0, len(on), 500):
        db.execute(update(Correction).where(Correction.id.in_(on[part : part + 500])).values(current=True))
    return passes


def edit_labels(db: Session, *, drive: Drive, user: User, kind: str, start: int, end: int) -> LabelEdit:
    """Revert (each frame of [start, end] back to its previous kept sample, unlabeled if it
    had none) or clear (unlabeled) the caller's labels on a frame range."""
    if not 0 <= start <= end < drive.n_frames:
        msg = f"[{start}, {end}] is not a frame range of the drive (0 to {drive.n_frames - 1})"
        raise Invalid("start", msg)
    if db.get_bind().dialect.name != "sqlite":  # one writer per annotator, as for batches
        db.execute(select(User.id).where(User.id == user.id).with_for_update())
    rows = db.execute(
        select(Correction.id, Correction.frame_index, Correction.order_key, Correction.current)
        .where(
            Correction.drive_id == drive.id,
            Correction.user_id == user.id,
            Correction.frame_index >= start,
            Correction.frame_index <= end,
        )
        .order_by(Correction.frame_index, Correction.order_key)
    ).all()
    on: list[int] = []
    off: list[int] = []
    prev: dict[int, int] = {}  # frame -> id of the sample before the current one
    for cid, frame, _key, current in rows:
        if current:
            off.append(cid)
            if kind == "revert" and frame in prev:
                on.append(prev[frame])
        else:
            prev[frame] = cid
    # (A sample newer than the current one, made history by an earlier revert, comes after it
    # in this order, so it is never taken for the previous one.)
    what = f"{'clearing' if kind == 'clear' else 'reverting'} frames {start}-{end}"
    refuse_if_approved(
        db, set(db.scalars(select(Correction.pass_id).where(Correction.id.in_(on + off or [-1])))), what=what
    )
    edit = LabelEdit(
        drive_id=drive.id,
        user_id=user.id,
        kind=kind,
        start=start,
        end=end,
        changes={"on": on, "off": off, "frames": len(off)},  # one current sample per frame
    )
    _recount(db, _flip(db, on, off))
    db.add(edit)
    db.flush()
    return edit


def undo_edit(db: Session, *, drive: Drive, user: User) -> LabelEdit:
    """Undo the caller's last revert or clear on this drive (as a new edit): frames labeled
    again since then keep their new sample."""
    last = db.scalar(
        select(LabelEdit)
        .where(
            LabelEdit.drive_id == drive.id,
            LabelEdit.user_id == user.id,
            LabelEdit.kind.in_(EDIT_KINDS),
            LabelEdit.undone.is_(False),
        )
        .order_by(LabelEdit.id.desc())
        .limit(1)
    )
    if last is None:
        raise Conflict(f"you have no undo or clear to undo on drive {drive.id}", code="nothing_to_undo")
    made_on = [int(i) for i in last.changes.get("on", [])]
    made_off = [int(i) for i in last.changes.get("off", [])]
    still_on = list(
        db.scalars(
            select(Correction.id).where(Correction.id.in_(made_on or [-1]), Correction.current.is_(True))
        )
    )
    touched = set(db.scalars(select(Correction.pass_id).where(Correction.id.in_(made_on + made_off or [-1]))))
    refuse_if_approved(db, touched, what=f"undoing the {last.kind} of frames {last.start}-{last.end}")
    _flip(db, [], still_on)
    busy = set(
        db.scalars(
            select(Correction.frame_index).where(
                Correction.drive_id == drive.id,
                Correction.user_id == user.id,
                Correction.current.is_(True),
                Correction.frame_index >= last.start,
                Correction.frame_index <= last.end,
            )
        )
    )
    restored = [
        (cid, frame)
        for cid, frame in db.execute(
            select(Correction.id, Correction.frame_index).where(Correction.id.in_(made_off or [-1]))
        ).all()
        if frame not in busy
    ]
    back = [cid for cid, _ in restored]
    frames_off = set(db.scalars(select(Correction.frame_index).where(Correction.id.in_(still_on or [-1]))))
    passes = _flip(db, back, []) | set(
        db.scalars(select(Correction.pass_id).where(Correction.id.in_(still_on or [-1])).distinct())
    )
    _recount(db, passes)
    last.undone = True
    edit = LabelEdit(
        drive_id=drive.id,
        user_id=user.id,
        kind="undo",
        start=last.start,
        end=last.end,
        changes={"on": back, "off": still_on, "frames": len(frames_off | {f for _, f in restored})},
        undoes=last.id,
    )
    db.add(edit)
    db.flush()
    return edit
