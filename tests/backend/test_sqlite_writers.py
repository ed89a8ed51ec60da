"""Two writer processes on the embedded SQLite database (API + a worker) doing
read-then-write transactions: with BEGIN IMMEDIATE neither sees "database is locked"
and no update is lost."""

from __future__ import annotations

import multiprocessing as mp

from sqlalchemy import select

from backend.db import make_engine, write_session
from backend.migrate import upgrade
from backend.models import Project


def _increment(url: str, n: int) -> None:
    engine = make_engine(url)
    for _ in range(n):
        with write_session(engine) as db:
            project = db.scalar(select(Project).where(Project.name == "counter"))
            assert project is not None
            project.description = str(int(project.description) + 1)  # read, then write
    engine.dispose()


def test_concurrent_read_then_write_transactions_lose_nothing(tmp_path):
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    upgrade(url)
    engine = make_engine(url)
    with write_session(engine) as db:
        db.add(Project(name="counter", description="0"))
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_increment, args=(url, 100)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]
    with write_session(engine) as db:
        assert db.scalar(select(Project.description).where(Project.name == "counter")) == "200"
    engine.dispose()


def test_docs_page_is_served(client):
    r = client.get("/api/docs")
    assert r.status_code == 200 and "swagger" in r.text.lower()


def test_many_concurrent_writing_requests_on_one_server_all_succeed(tmp_path):
    """More writing requests at once than the server has threads (60 > 40), on one uvicorn
    process over SQLite: each waits its turn in the event loop and all are stored. Before the
    per-process writer queue they held every thread while waiting for SQLite's write lock, so
    the one holding it got no thread to finish on: all waited out the 30 s timeouts and failed."""
    import threading
    import time

    import httpx
    import uvicorn

    from backend.core.config import Settings
    from backend.main import create_app
    from backend.models import Role
    from backend.services import users
    from tests.backend.drive_helpers import core_zip

    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    upgrade(url)
    settings = Settings(
        env="test", data_dir=tmp_path / "var", database_url=url, storage_url=str(tmp_path / "st")
    )
    app = create_app(settings)
    with write_session(app.state.engine) as db:
        user = users.create_user(db, username="root", password="correct horse", role=Role.admin)
        token, _ = users.create_api_token(db, user=user, name="t", expires_in_days=1)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    base = f"http://127.0.0.1:{server.servers[0].sockets[0].getsockname()[1]}"
    auth = {"Authorization": f"Bearer {token}"}
    try:
        with httpx.Client(base_url=base, headers=auth, timeout=120) as c:
            pid = c.post("/api/projects", json={"name": "P"}).json()["id"]
            files = [("file", ("d.zip", core_zip(tmp_path, n=200)))]
            did = c.post(f"/api/projects/{pid}/drives", data={"format": "backseat"}, files=files).json()["id"]
            pass_id = c.post(f"/api/drives/{did}/passes", json={}).json()["id"]
        n = 60
        start = threading.Barrier(n)
        status: list[int] = []

        def post(seq: int) -> None:
            body = {"batch_id": f"b{seq}", "seq": seq, "samples": [{"frame": seq, "c_deg": 1.0}]}
            with httpx.Client(base_url=base, headers=auth, timeout=120) as c:
                start.wait()
                status.append(c.post(f"/api/passes/{pass_id}/batches", json=body).status_code)

        threads = [threading.Thread(target=post, args=(i,)) for i in range(n)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert status == [200] * n
        with httpx.Client(base_url=base, headers=auth) as c:
            labels = c.get(f"/api/drives/{did}/labels").json()["annotators"]["root"]
        assert [i for i, v in enumerate(labels) if v is not None] == list(range(n))
    finally:
        server.should_exit = True
        thread.join(10)
        app.state.engine.dispose()
