"""The disk fills while a drive is imported: the upload gets a clear 507 (plain and
streamed), nothing of the drive is left in storage or the database, and once there is room
the next import works without a restart. Storage is a real 3 MB tmpfs mounted for the test."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend.core.config import Settings
from backend.db import read_session, write_session
from backend.main import create_app
from backend.migrate import upgrade
from backend.models import Drive, Frame, Role
from backend.services import users
from tests.backend.drive_helpers import zip_dir
from tests.conftest import need

pytestmark = pytest.mark.slow


@pytest.fixture
def tiny_disk(tmp_path):
    mount = tmp_path / "store"
    mount.mkdir()
    ok = (
        os.geteuid() == 0
        and subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)], capture_output=True
        ).returncode
        == 0
    )
    need(ok, "cannot mount a tmpfs here (needs root and mount permission)")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def _drive_zip(tmp_path, n: int, name: str) -> bytes:
    from backseat.drive import Drive as CoreDrive

    rng = np.random.default_rng(n)
    # Noise compresses badly: each 160x120 frame is ~40 KB as JPEG.
    d = CoreDrive(
        theta=np.zeros(n),
        t=np.arange(n) / 20.0,
        speed=np.full(n, 5.0),
        pose=np.zeros((n, 3)),
        frames=rng.integers(0, 256, (n, 120, 160, 3), dtype=np.uint8),
        meta={"name": name},
    )
    d.save(tmp_path / name)
    return zip_dir(tmp_path / name)


def test_import_on_a_full_disk_fails_cleanly_and_the_next_one_works(tmp_path, tiny_disk):
    settings = Settings(
        env="test",
        data_dir=tmp_path / "var",
        database_url=f"sqlite:///{tmp_path / 'db.sqlite'}",
        storage_url=str(tiny_disk),
    )
    upgrade(settings.database_url)
    app = create_app(settings)
    with write_session(app.state.engine) as db:
        users.create_user(db, username="root", password="correct horse", role=Role.admin)
    big = _drive_zip(tmp_path, 150, "big")  # ~6 MB of frames for a 3 MB disk
    with TestClient(app, base_url="https://testserver") as c:
        c.post("/api/auth/login", json={"username": "root", "password": "correct horse"})
        c.headers["X-CSRF-Token"] = c.cookies["backseat_csrf"]
        pid = c.post("/api/projects", json={"name": "P"}).json()["id"]

        r = c.post(
            f"/api/projects/{pid}/drives", files=[("file", ("big.zip", big))], data={"format": "backseat"}
        )
        assert r.status_code == 507, r.text
        assert r.json()["error"]["code"] == "insufficient_storage" and "full" in r.json()["error"]["message"]

        r = c.post(
            f"/api/projects/{pid}/drives?stream=true",
            files=[("file", ("big.zip", big))],
            data={"format": "backseat"},
        )
        last = json.loads(r.text.strip().splitlines()[-1])
        assert last["stage"] == "error" and last["error"]["code"] == "insufficient_storage"

        with read_session(app.state.engine) as db:
            assert db.scalar(select(func.count()).select_from(Drive)) == 0
            assert db.scalar(select(func.count()).select_from(Frame)) == 0
        left = [p for p in tiny_disk.rglob("*") if p.is_file() and ".health" not in p.parts]
        assert left == [], f"half-written files left behind: {left[:5]}"

        small = _drive_zip(tmp_path, 8, "small")
        r = c.post(
            f"/api/projects/{pid}/drives", files=[("file", ("small.zip", small))], data={"format": "backseat"}
        )
        assert r.status_code == 201, r.text
        assert c.get(f"/api/drives/{r.json()['id']}/frames/0/image").status_code == 200
    app.state.engine.dispose()
