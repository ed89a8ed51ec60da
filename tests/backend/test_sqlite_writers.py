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
