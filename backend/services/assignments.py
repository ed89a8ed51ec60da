"""Bulk assignment of drives to annotators, balanced by remaining labeling minutes."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.domain_errors import Invalid
from backend.models import Correction, Drive, DriveAssignment, LabelingPass, Project, User
from backend.services import access


def _bad(field: str, message: str) -> Invalid:
    return Invalid(field, message)


def remaining_minutes(db: Session, user_ids: Sequence[int]) -> dict[int, float]:
    """Per annotator: minutes of drive still to label in their queue (assigned, not completed,
    times the fraction of frames they have not labeled)."""
    rows = db.execute(
        select(DriveAssignment.user_id, Drive.id, Drive.duration_s, Drive.n_frames)
        .join(Drive, Drive.id == DriveAssignment.drive_id)
        .where(DriveAssignment.user_id.in_(list(user_ids) or [-1]), Drive.deleted_at.is_(None))
    ).all()
    drive_ids = list({r[1] for r in rows})
    labeled = {
        (u, d): n
        for u, d, n in db.execute(
            select(Correction.user_id, Correction.drive_id, func.count(func.distinct(Correction.frame_index)))
            .where(Correction.drive_id.in_(drive_ids or [-1]), Correction.current.is_(True))
            .group_by(Correction.user_id, Correction.drive_id)
        ).all()
    }
    done = set(
        db.execute(
            select(LabelingPass.user_id, LabelingPass.drive_id).where(
                LabelingPass.drive_id.in_(drive_ids or [-1]), LabelingPass.completed_at.is_not(None)
            )
        ).all()
    )
    out = {u: 0.0 for u in user_ids}
    for u, d, seconds, n in rows:
        if (u, d) in done:
            continue
        left = 1.0 - (labeled.get((u, d), 0) / n if n else 0.0)
        out[u] += (seconds or 0.0) * max(0.0, left) / 60.0
    return out


def bulk_assign(
    db: Session, *, project: Project, drive_ids: Sequence[int], user_ids: Sequence[int], k: int
) -> tuple[list[dict[str, Any]], int]:
    """Returns (the assignments made, how many drives already had k of these annotators)."""
    users = list(dict.fromkeys(user_ids))
    if k > len(users):
        raise _bad("k", f"k = {k} needs at least {k} annotators, got {len(users)}")
    names: dict[int, str] = {}
    for uid in users:
        target = db.get(User, uid)
        if target is None or access.project_role(db, target, project.id) is None:
            raise _bad("user_ids", f"user {uid} is not a member of project {project.name!r}")
        names[uid] = target.username
    drives = list(
        db.scalars(
            select(Drive).where(
                Drive.project_id == project.id, Drive.deleted_at.is_(None), Drive.id.in_(drive_ids)
            )
        )
    )
    missing = sorted(set(drive_ids) - {d.id for d in drives})
    if missing:
        raise _bad("drive_ids", f"drive {missing[0]} is not a drive of project {project.name!r}")
    have: dict[int, set[int]] = {}
    for d, u in db.execute(
        select(DriveAssignment.drive_id, DriveAssignment.user_id).where(
            DriveAssignment.drive_id.in_([d.id for d in drives]), DriveAssignment.user_id.in_(users)
        )
    ).all():
        have.setdefault(d, set()).add(u)
    load = remaining_minutes(db, users)
    created: list[dict[str, Any]] = []
    kept = 0
    for d in sorted(drives, key=lambda x: (-x.duration_s, x.id)):  # longest first balances best
        already = have.get(d.id, set())
        need = k - len(already)
        if need <= 0:
            kept += 1
            continue
        pick = sorted((u for u in users if u not in already), key=lambda u: (load[u], users.index(u)))[:need]
        for u in pick:
            a = DriveAssignment(drive_id=d.id, user_id=u)
            db.add(a)
            load[u] += d.duration_s / 60.0
            created.append({"drive_id": d.id, "user_id": u, "username": names[u], "assigned_at": None})
    db.flush()
    for c in created:
        c["assigned_at"] = db.get(DriveAssignment, (c["drive_id"], c["user_id"])).assigned_at  # type: ignore[union-attr]
    created.sort(key=lambda c: (c["drive_id"], c["user_id"]))
    return created, kept
