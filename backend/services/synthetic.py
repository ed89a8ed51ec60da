"""The synthetic backseat driver (:mod:`backseat.sim.labeler`) as an annotator of the project:
an admin has it label a drive recorded in the built-in simulator, and its corrections are
stored as a labeling pass of an account marked synthetic (``User.synthetic``), which the
queue, the team dashboard and agreement show as such, so a team can compare people with it
or bootstrap a project.

It needs the track the drive was driven on (the labeler compares θ with the optimal
controller from the same pose), so only a drive recorded by ``backseat.sim`` (its meta names
the track and its seed) can be labeled; any other is refused with a 422 saying why.
"""

from __future__ import annotations

import itertools

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db import fetch_tuples
from backend.domain_errors import Conflict, Invalid
from backend.models import Drive, Frame, LabelingPass, Role, User
from backend.services import labels as label_service
from backseat.drive import Drive as CoreDrive
from backseat.sim.labeler import Annotator, track_for_drive

SOURCE = label_service.SYNTHETIC
"""``LabelingPass.source`` of the synthetic driver's passes."""


def synthetic_user(db: Session, annotator: Annotator) -> User:
    """The login-less account the synthetic annotator's labels belong to."""
    username = f"synthetic:{annotator.name}"[:64]
    user = db.scalar(select(User).where(User.username == username))
    if user is None:
        user = User(
            username=username,
            password_hash="!synthetic",  # not an argon2 hash: nobody can log in as it
            role=Role.annotator,
            is_active=False,
            settings={"imported": True, "synthetic": True, "annotator": annotator.describe()},
        )
        db.add(user)
        db.flush()
    return user


def _core_drive(db: Session, drive: Drive) -> CoreDrive:
    rows = fetch_tuples(
        db,
        select(Frame.t, Frame.theta, Frame.speed, Frame.x, Frame.y, Frame.yaw)
        .where(Frame.drive_id == drive.id)
        .order_by(Frame.index),
    )
    a = np.fromiter(itertools.chain.from_iterable(rows), dtype=np.float64, count=6 * len(rows)).reshape(-1, 6)
    return CoreDrive(
        theta=a[:, 1],
        t=a[:, 0],
        speed=a[:, 2],
        pose=a[:, 3:6],
        theta_max_deg=drive.theta_max_deg,
        meta=drive.meta,
    )


def _refuse(drive: Drive, why: str) -> Invalid:
    msg = f"drive {drive.id} cannot be labeled by the synthetic backseat driver: {why}"
    return Invalid("drive_id", why, code="not_simulated", exact=True, summary=msg)


def label_drive(db: Session, *, drive: Drive, annotator: Annotator | None = None) -> LabelingPass:
    """Label every frame of ``drive`` with the synthetic annotator; a new completed pass.
    409 if it has labeled this drive already (its labels are seeded: the same again)."""
    annotator = annotator or Annotator()
    meta = drive.meta or {}
    if "track" not in meta:
        raise _refuse(drive, "it was not recorded in the built-in simulator (its meta names no track)")
    if drive.n_frames < 2:
        raise _refuse(drive, f"it has {drive.n_frames} frames")
    core = _core_drive(db, drive)
    try:
        track = track_for_drive(core)
    except (ValueError, OSError) as e:
        raise _refuse(drive, f"its track cannot be rebuilt ({e})") from None
    user = synthetic_user(db, annotator)
    earlier = db.scalar(
        select(LabelingPass.id).where(LabelingPass.drive_id == drive.id, LabelingPass.user_id == user.id)
    )
    if earlier is not None:
        raise Conflict(f"drive {drive.id} is already labeled by {user.username} (pass {earlier})")
    corrections = annotator.label(core, track).astype(np.float64)
    lp = label_service.import_labels(db, drive=drive, user=user, corrections_deg=corrections, source=SOURCE)
    lp.device = annotator.describe()
    db.flush()
    return lp
