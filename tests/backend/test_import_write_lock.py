"""Issue #23 item 2: on SQLite one import held the write lock (and the server's writer turn)
for its whole duration, so a label batch or a login waited for it (93.5 s behind a 97 s
import). An import now commits in short steps under a hidden drive: other writes go ahead
between them, readers never see the half-made drive, and a failure leaves nothing."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from sqlalchemy import func, select

from backend.db import write_session
from backend.migrate import upgrade
from backend.models import Correction, Drive, Frame, LabelingPass, Role, User
from backend.services import drives as drive_service
from backend.services import users
from tests.backend.drive_helpers import authors_csv, core_zip

WAIT_S = 60
"""Bound on waiting for an outcome (a hung request fails the test instead of hanging it)."""


@pytest.fixture
def server(tmp_path: Path) -> Iterator[tuple[str, object]]:
    """A real uvicorn server (event loop + threadpool, as in production) on SQLite."""
    import uvicorn

    from backend.core.config import Settings
    from backend.main import create_app

    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    upgrade(url)
    settings = Settings(
        env="test", data_dir=tmp_path / "var", database_url=url, storage_url=str(tmp_path / "st")
    )
    app = create_app(settings)
    with write_session(app.state.engine) as db:
        root = users.create_user(db, username="root", password="correct horse", role=Role.admin)
        users.create_user(db, username="ann", password="correct horse", role=Role.annotator)
        token, _ = users.create_api_token(db, user=root, name="t", expires_in_days=1)
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning"))
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + WAIT_S
    while not srv.started:  # outcome wait: the server reports it is listening
        assert time.monotonic() < deadline, "server did not start"
        time.sleep(0.05)
    base = f"http://127.0.0.1:{srv.servers[0].sockets[0].getsockname()[1]}"
    app.state.test_token = token
    try:
        yield base, app
    finally:
        srv.should_exit = True
        thread.join(10)
        app.state.engine.dispose()
        drive_service.after_step.clear()


def _client(base: str, app) -> httpx.Client:  # type: ignore[no-untyped-def]
    return httpx.Client(
        base_url=base, headers={"Authorization": f"Bearer {app.state.test_token}"}, timeout=WAIT_S
    )


@pytest.mark.parametrize("stream", [False, True])
def test_label_batch_and_login_complete_while_an_import_is_in_progress(server, tmp_path, stream):
    base, app = server
    with _client(base, app) as c:
        pid = c.post("/api/projects", json={"name": "P"}).json()["id"]
        files = [("file", ("small.zip", core_zip(tmp_path, n=20)))]
        did = c.post(f"/api/projects/{pid}/drives", data={"format": "backseat"}, files=files).json()["id"]
        pass_id = c.post(f"/api/drives/{did}/passes", json={}).json()["id"]

    paused, resume = threading.Event(), threading.Event()

    def hold(step: str, n: int) -> None:
        if step == "rows" and n == drive_service.ROW_BATCH:  # between the 1st and 2nd chunk of rows
            paused.set()
            assert resume.wait(WAIT_S)

    drive_service.after_step.append(hold)
    big = core_zip(tmp_path, n=drive_service.ROW_BATCH + 500, seed=1)
    result: dict[str, object] = {}

    def do_import() -> None:
        with _client(base, app) as c:
            r = c.post(
                f"/api/projects/{pid}/drives",
                params={"stream": "true"} if stream else None,
                data={"format": "backseat"},
                files=[("file", ("big.zip", big))],
            )
            result["status"] = r.status_code
            result["body"] = json.loads(r.text.strip().splitlines()[-1]) if stream else r.json()

    importer = threading.Thread(target=do_import)
    importer.start()
    try:
        assert paused.wait(WAIT_S), "the import never reached its rows"
        # the import is in progress (half its rows stored): other writes go ahead now
        with _client(base, app) as c:
            body = {"batch_id": "b0", "seq": 0, "samples": [{"frame": 3, "c_deg": 2.0}]}
            assert c.post(f"/api/passes/{pass_id}/batches", json=body).status_code == 200
            listed = c.get(f"/api/projects/{pid}/drives").json()["items"]
            with_deleted = c.get(f"/api/projects/{pid}/drives", params={"include_deleted": "true"}).json()[
                "items"
            ]
        with httpx.Client(base_url=base, timeout=WAIT_S) as anon:
            login = anon.post("/api/auth/login", json={"username": "ann", "password": "correct horse"})
        assert login.status_code == 200, login.text
        # readers never see the half-made drive, not even among the deleted ones
        assert [d["id"] for d in listed] == [did]
        assert [d["id"] for d in with_deleted] == [did]
        assert importer.is_alive()  # still paused, not finished
    finally:
        resume.set()
        importer.join(WAIT_S)
    assert result["status"] == (200 if stream else 201), result
    new = result["body"]["drive"] if stream else result["body"]  # type: ignore[index]
    assert new["n_frames"] == drive_service.ROW_BATCH + 500
    with _client(base, app) as c:
        assert [d["id"] for d in c.get(f"/api/projects/{pid}/drives").json()["items"]] == [did, new["id"]]
        assert c.get(f"/api/drives/{did}/labels").json()["annotators"]["root"][3] == 2.0


def _counts(app) -> dict[str, int]:  # type: ignore[no-untyped-def]
    with write_session(app.state.engine) as db:
        return {
            m.__name__: int(db.scalar(select(func.count()).select_from(m)) or 0)
            for m in (Drive, Frame, LabelingPass, Correction, User)
        }


@pytest.mark.parametrize(
    ("fails_at", "upload"),
    [
        (
            "rows",
            lambda tmp: ("big.zip", core_zip(tmp, n=drive_service.ROW_BATCH + 500, seed=2), "backseat", {}),
        ),
        ("labels", lambda tmp: ("swerve.csv", authors_csv(60), "authors", {"annotator": "jake"})),
    ],
)
def test_an_import_failing_midway_leaves_no_drive_rows_frames_or_accounts(server, tmp_path, fails_at, upload):
    base, app = server
    with _client(base, app) as c:
        pid = c.post("/api/projects", json={"name": "P"}).json()["id"]
    before = _counts(app)
    stored: list[int] = []

    def fail(step: str, n: int) -> None:
        if step == "drive":
            stored.append(n)
        if step == fails_at:  # some rows are committed by now
            raise OSError("the disk went away")

    drive_service.after_step.append(fail)
    name, data, fmt, form = upload(tmp_path)
    with _client(base, app) as c:
        r = c.post(
            f"/api/projects/{pid}/drives",
            params={"stream": "true"},
            data={"format": fmt, **form},
            files=[("file", (name, data))],
        )
        last = json.loads(r.text.strip().splitlines()[-1])
        assert last["stage"] == "error" and "nothing was kept" in last["error"]["message"]
        assert c.get(f"/api/projects/{pid}/drives", params={"include_deleted": "true"}).json()["items"] == []
        assert c.get(f"/api/drives/{stored[0]}").status_code == 404
        assert c.post(f"/api/drives/{stored[0]}/restore").status_code == 404
    assert stored, "the import never made its hidden drive"
    assert _counts(app) == before  # no drive, frame rows, passes, labels or annotator accounts
    assert not (tmp_path / "st" / "drives" / str(stored[0])).exists()  # no frames in storage


def _labeled_project(c: httpx.Client, tmp_path: Path) -> tuple[int, int]:
    """A project with one drive labeled on a few frames; returns (project id, pass id)."""
    pid = c.post("/api/projects", json={"name": "P"}).json()["id"]
    files = [("file", ("small.zip", core_zip(tmp_path, n=20)))]
    did = c.post(f"/api/projects/{pid}/drives", data={"format": "backseat"}, files=files).json()["id"]
    pass_id = c.post(f"/api/drives/{did}/passes", json={}).json()["id"]
    body = {"batch_id": "b0", "seq": 0, "samples": [{"frame": k, "c_deg": 3.0} for k in range(10)]}
    assert c.post(f"/api/passes/{pass_id}/batches", json=body).status_code == 200
    return pid, pass_id


def test_label_batch_completes_while_a_snapshot_is_built_and_the_snapshot_is_hidden_till_ready(
    server, tmp_path, monkeypatch
):
    from backend.services import datasets as dataset_service

    base, app = server
    with _client(base, app) as c:
        pid, pass_id = _labeled_project(c, tmp_path)
    writing, resume = threading.Event(), threading.Event()
    write_files = dataset_service._write_files

    def held(storage, plan):  # type: ignore[no-untyped-def]
        writing.set()
        assert resume.wait(WAIT_S)
        write_files(storage, plan)

    monkeypatch.setattr(dataset_service, "_write_files", held)
    result: dict[str, httpx.Response] = {}

    def snapshot() -> None:
        with _client(base, app) as c:
            result["r"] = c.post(f"/api/projects/{pid}/datasets", json={"name": "s1"})

    builder = threading.Thread(target=snapshot)
    builder.start()
    try:
        assert writing.wait(WAIT_S), "the snapshot never got to its files"
        with _client(base, app) as c:
            body = {"batch_id": "b1", "seq": 1, "samples": [{"frame": 12, "c_deg": 1.0}]}
            assert c.post(f"/api/passes/{pass_id}/batches", json=body).status_code == 200
            assert c.get(f"/api/projects/{pid}/datasets").json()["items"] == []  # not there while building
        assert builder.is_alive()
    finally:
        resume.set()
        builder.join(WAIT_S)
    r = result["r"]
    assert r.status_code == 201 and r.json()["status"] == "ready", r.text
    with _client(base, app) as c:
        assert [s["name"] for s in c.get(f"/api/projects/{pid}/datasets").json()["items"]] == ["s1"]


def test_a_snapshot_failing_while_writing_its_files_leaves_no_row_and_the_name_free(
    server, tmp_path, monkeypatch
):
    import errno

    from backend.models import DatasetSnapshot
    from backend.services import datasets as dataset_service

    base, app = server
    with _client(base, app) as c:
        pid, _ = _labeled_project(c, tmp_path)
    write_files = dataset_service._write_files

    def full(storage, plan):  # type: ignore[no-untyped-def]
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(dataset_service, "_write_files", full)
    with _client(base, app) as c:
        r = c.post(f"/api/projects/{pid}/datasets", json={"name": "s1"})
        assert r.status_code == 507, r.text
        assert c.get(f"/api/projects/{pid}/datasets").json()["items"] == []
    with write_session(app.state.engine) as db:
        assert db.scalar(select(func.count()).select_from(DatasetSnapshot)) == 0
    monkeypatch.setattr(dataset_service, "_write_files", write_files)
    with _client(base, app) as c:
        assert c.post(f"/api/projects/{pid}/datasets", json={"name": "s1"}).status_code == 201


def test_serve_removes_imports_a_killed_process_left_but_not_running_ones(tmp_path):
    from datetime import timedelta

    from sqlalchemy import insert

    from backend.core.config import Settings
    from backend.db import make_engine
    from backend.models import Project, utcnow
    from backend.storage import Storage

    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    upgrade(url)
    engine = make_engine(url)
    storage = Storage.from_settings(
        Settings(env="test", data_dir=tmp_path / "var", database_url=url, storage_url=str(tmp_path / "st"))
    )
    ids = {}
    with write_session(engine) as db:
        p = Project(name="P")
        db.add(p)
        db.flush()
        for which, age in (("abandoned", timedelta(hours=7)), ("running", timedelta(minutes=5))):
            d = Drive(project_id=p.id, name=which, theta_max_deg=25.0, meta={"importing": True})
            d.deleted_at = d.created_at = utcnow() - age
            db.add(d)
            db.flush()
            d.storage_prefix = f"drives/{d.id}"
            db.execute(
                insert(Frame), [{"drive_id": d.id, "index": i, "t": i / 20, "theta": 0.0} for i in range(3)]
            )
            storage.write_bytes(f"drives/{d.id}/drive.json", b"{}")
            ids[which] = d.id
    assert drive_service.discard_abandoned_imports(engine, storage) == 1
    with write_session(engine) as db:
        assert [d.name for d in db.scalars(select(Drive))] == ["running"]
        assert db.scalar(select(func.count()).select_from(Frame)) == 3
    assert not storage.exists(f"drives/{ids['abandoned']}") and storage.exists(f"drives/{ids['running']}")
    engine.dispose()
