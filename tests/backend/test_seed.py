"""The demo seed: one simulated drive of each kind, assigned, with synthetic labels."""

from __future__ import annotations

from sqlalchemy import select

from backend.models import Drive, DriveAssignment, Role
from backend.services import users
from backend.services.setup import DEMO_DRIVES, seed_demo
from backend.storage import Storage


def test_seed_demo_is_labelable_at_once_and_idempotent(db, settings, login):
    client = login("ann", Role.annotator)
    storage = Storage.from_settings(settings)
    project = seed_demo(db, storage=storage, seconds=1.0, tracks_per_kind=1)
    db.commit()
    drives = db.scalars(select(Drive).where(Drive.project_id == project.id)).all()
    assert len(drives) == len(DEMO_DRIVES)
    assert {d.meta["driver"] for d in drives} == {"optimal", "swerve", "lane_change"}
    assert all(d.has_images and d.n_frames >= 10 for d in drives)
    queue = client.get("/api/me/queue").json()["items"]
    assert len(queue) == len(DEMO_DRIVES)
    cov = client.get(f"/api/drives/{drives[1].id}/coverage").json()["items"]
    assert [c["username"] for c in cov] == ["synthetic:synthetic-0"] and cov[0]["fraction"] == 1.0
    assert client.get("/api/me/queue").json()["items"][0]["synthetic_labels"] is True  # marked as such
    users.create_user(db, username="late", password="correct horse", role=Role.annotator)
    seed_demo(db, storage=storage, seconds=1.0, tracks_per_kind=1)
    db.commit()
    assert len(db.scalars(select(Drive).where(Drive.project_id == project.id)).all()) == len(DEMO_DRIVES)
    late = db.scalar(select(users.User).where(users.User.username == "late"))
    assert db.scalar(select(DriveAssignment).where(DriveAssignment.user_id == late.id)) is not None
