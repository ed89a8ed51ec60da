"""First-run set-up shared by ``make run`` and tests: migrations, the admin account,
and the demo project."""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.core.config import get_settings
from backend.core.security import generate_password
from backend.models import Drive as DriveRow
from backend.models import DriveAssignment, Project, ProjectMember, Role, User
from backend.services import users
from backend.storage import Storage

DEMO_PROJECT = "Demo"


def ensure_admin(db: Session, *, username: str = "admin") -> str | None:
    """Create the admin account if there is none; returns its generated password the
    first time only (None when an admin already exists)."""
    if db.scalar(select(User).where(User.role == Role.admin)) is not None:
        return None
    password = generate_password()
    users.create_user(db, username=username, password=password, role=Role.admin)
    return password


DEMO_DRIVES: tuple[tuple[str, str | None], ...] = (
    ("optimal", None),
    ("swerve", "left"),
    ("swerve", "right"),
    ("lane_change", "left"),
    ("lane_change", "right"),
)
"""The paper's kinds of drives: optimal, swerving and lane changes on either side."""


DEMO_TRACK = "paper-like"
DEMO_SECONDS = 60.0
DEMO_TRACKS_PER_KIND = 2
"""10 minutes of driving in all: enough for the default preset to train a model that stays on
the road for the whole evaluation (bench/demo_quality.py measures it)."""


def seed_demo(
    db: Session,
    *,
    storage: Storage | None = None,
    seconds: float = DEMO_SECONDS,
    tracks_per_kind: int = DEMO_TRACKS_PER_KIND,
    drives: bool = True,
) -> Project:
    """A demo project every user belongs to: each kind of drive recorded by the scripted
    demonstrators on ``tracks_per_kind`` training tracks of the paper-like preset, labeled by
    the synthetic backseat driver, and assigned to every annotator. Idempotent."""
    project = db.scalar(select(Project).where(Project.name == DEMO_PROJECT))
    if project is None:
        project = Project(name=DEMO_PROJECT, description="Simulated drives to try labeling on.")
        db.add(project)
        db.flush()
    member_ids = set(db.scalars(select(ProjectMember.user_id).where(ProjectMember.project_id == project.id)))
    for user in db.scalars(select(User).where(User.is_active.is_(True))):
        if user.id not in member_ids:
            db.add(ProjectMember(project_id=project.id, user_id=user.id, role=user.role))
    db.flush()
    if (
        drives
        and db.scalar(select(func.count()).select_from(DriveRow).where(DriveRow.project_id == project.id))
        == 0
    ):
        _seed_drives(db, project, storage or Storage.from_settings(get_settings()), seconds, tracks_per_kind)
    labelers = db.scalars(
        select(ProjectMember.user_id).where(
            ProjectMember.project_id == project.id, ProjectMember.role.in_([Role.annotator, Role.admin])
        )
    ).all()
    for drive in db.scalars(
        select(DriveRow).where(DriveRow.project_id == project.id, DriveRow.deleted_at.is_(None))
    ):
        for uid in labelers:
            if db.get(DriveAssignment, (drive.id, uid)) is None:
                db.add(DriveAssignment(drive_id=drive.id, user_id=uid))
    return project


def _seed_drives(
    db: Session, project: Project, storage: Storage, seconds: float, tracks_per_kind: int
) -> None:
    import tempfile
    from pathlib import Path

    from backend.importers import ImportOptions
    from backend.services.drives import ingest
    from backend.services.synthetic import label_drive
    from backseat.sim.demonstrators import make_driver
    from backseat.sim.labeler import Annotator
    from backseat.sim.record import record

    annotator = Annotator(name="synthetic-0")
    with tempfile.TemporaryDirectory(prefix="backseat-demo-") as tmp:
        for k, (kind, side) in enumerate(DEMO_DRIVES):
            for j in range(tracks_per_kind):
                seed = 10 * k + j  # training-split tracks, one per drive
                drive = record(
                    make_driver(kind, side), seconds=seconds, seed=seed, track=DEMO_TRACK, track_seed=seed
                )
                name = kind.replace("_", " ") + (f" ({side})" if side else "")
                drive.meta["name"] = f"demo: {name}" + (f", track {j + 1}" if tracks_per_kind > 1 else "")
                folder = drive.save(Path(tmp) / f"drive-{k}-{j}")
                row = ingest(
                    db, storage, project=project, source=folder, options=ImportOptions(format="backseat")
                )
                # labeled as an admin's "synthetic labels" would: marked synthetic wherever it shows
                label_drive(db, drive=row, annotator=annotator)
