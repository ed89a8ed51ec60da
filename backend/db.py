"""Engine and sessions.

SQLite (the embedded default) runs in WAL mode with a busy timeout, and every
writing transaction starts with ``BEGIN IMMEDIATE``: two writer processes (API
and workers) otherwise hit "database is locked" on read-then-write transactions,
because a deferred transaction cannot upgrade its read lock while another
writer holds one. PostgreSQL goes through psycopg 3 with ordinary transactions.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from typing import Any

from sqlalchemy import Engine, Select, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

from backend.core.config import get_settings


def make_engine(url: str) -> Engine:
    if url.startswith("sqlite"):
        engine = create_engine(url, connect_args={"timeout": 30, "check_same_thread": False})

        @event.listens_for(engine, "connect")
        def _sqlite_connect(dbapi_conn, _record):
            # Let SQLAlchemy, not pysqlite, decide when transactions begin.
            dbapi_conn.isolation_level = None
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA busy_timeout=30000")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.close()

        @event.listens_for(engine, "begin")
        def _sqlite_begin(conn):
            immediate = conn.get_execution_options().get("sqlite_immediate", False)
            conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

        return engine
    # Per process: with several uvicorn and Celery processes the total must stay under the
    # server's max_connections (PostgreSQL's default is 100); a request that waits longer
    # than pool_timeout for a connection gets a 503 with Retry-After (backend.errors).
    return create_engine(url, pool_pre_ping=True, pool_size=5, max_overflow=10, pool_timeout=10)


@lru_cache
def get_engine(url: str | None = None) -> Engine:
    return make_engine(url or get_settings().database_url)


def session_factory(engine: Engine, *, write: bool) -> sessionmaker[Session]:
    bind = engine.execution_options(sqlite_immediate=True) if write else engine
    return sessionmaker(bind=bind, expire_on_commit=False)


@contextmanager
def write_session(engine: Engine | None = None) -> Iterator[Session]:
    """A transaction that writes: committed on success, rolled back on error."""
    factory = session_factory(engine or get_engine(), write=True)
    with factory() as session, session.begin():
        yield session


@contextmanager
def read_session(engine: Engine | None = None) -> Iterator[Session]:
    factory = session_factory(engine or get_engine(), write=False)
    with factory() as session:
        yield session


FETCH_ROWS = 20_000
"""Rows turned into tuples per driver call in :func:`fetch_tuples`: psycopg's fetchall
converted a million rows in one call holding the GIL (~1 s on a loaded machine), which
stalled every request of the API process while a snapshot read its labels."""


def fetch_tuples(db: Session, stmt: Select[Any]) -> list[tuple[Any, ...]]:
    """A bulk read of plain values straight from the driver's cursor, in the session's
    transaction: no Row objects, which cost ~3/4 of reading a drive's frames or labels.
    Only for statements whose parameters are numbers (they are inlined)."""
    conn = db.connection()
    sql = str(stmt.compile(dialect=conn.dialect, compile_kwargs={"literal_binds": True}))
    cur = conn.connection.dbapi_connection.cursor()  # type: ignore[union-attr]
    try:
        cur.execute(sql)
        rows: list[tuple[Any, ...]] = []
        while part := cur.fetchmany(FETCH_ROWS):  # the GIL is free between parts
            rows.extend(part)
        return rows
    finally:
        cur.close()
