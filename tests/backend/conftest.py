"""Backend fixtures: a migrated database (SQLite and PostgreSQL), a settings object
pointing at a temporary data dir, the app, and logged-in clients."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from backend.core.config import Settings
from backend.db import session_factory
from backend.main import create_app
from backend.migrate import upgrade
from backend.models import Role
from backend.services import users
from tests.conftest import postgres_database


@pytest.fixture(scope="session")
def migrated_sqlite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A SQLite database migrated to head once per session; each test gets a copy of the
    file (migrating every test's database cost ~0.5 s a test)."""
    path = tmp_path_factory.mktemp("migrated") / "head.sqlite"
    upgrade(f"sqlite:///{path}")
    return path


@pytest.fixture(scope="session")
def migrated_postgres(postgres_admin_url: str) -> Iterator[str]:
    """A PostgreSQL database migrated to head once per session: the template each test's own
    database is created from (CREATE DATABASE ... TEMPLATE copies it in ~50 ms)."""
    with postgres_database(postgres_admin_url) as url:
        upgrade(url)  # alembic disposes of its engine: no connection is left to block copying
        yield url.rsplit("/", 1)[1]


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """Each backend test runs on SQLite and on PostgreSQL, each with its own database at the
    migrations' head."""
    if request.param == "sqlite":
        path = tmp_path / "test.sqlite"
        shutil.copyfile(request.getfixturevalue("migrated_sqlite"), path)
        yield f"sqlite:///{path}"
        return
    admin = request.getfixturevalue("postgres_admin_url")
    with postgres_database(admin, template=request.getfixturevalue("migrated_postgres")) as url:
        yield url


@pytest.fixture
def settings(database_url: str, tmp_path: Path) -> Settings:
    return Settings(
        env="test",
        data_dir=tmp_path / "var",
        database_url=database_url,
        storage_url=str(tmp_path / "storage"),
        login_lock_seconds=60,
    )


@pytest.fixture
def app(settings: Settings):  # type: ignore[no-untyped-def]
    application = create_app(settings)
    yield application
    application.state.engine.dispose()


@pytest.fixture
def db(app) -> Iterator[Session]:  # type: ignore[no-untyped-def]
    with session_factory(app.state.engine, write=True)() as session:
        yield session


@pytest.fixture
def make_user(db: Session) -> Callable[..., tuple[str, str]]:
    def make(
        username: str = "ann", role: Role = Role.annotator, password: str = "correct horse"
    ) -> tuple[str, str]:
        users.create_user(db, username=username, password=password, role=role)
        db.commit()
        return username, password

    return make


def _client(app) -> TestClient:  # type: ignore[no-untyped-def]
    # https so the Secure session cookie is sent back, as a browser does.
    return TestClient(app, base_url="https://testserver")


@pytest.fixture
def client(app) -> Iterator[TestClient]:  # type: ignore[no-untyped-def]
    with _client(app) as c:
        yield c


@pytest.fixture
def login(app, make_user) -> Callable[..., TestClient]:  # type: ignore[no-untyped-def]
    """A client logged in through /api/auth/login, sending the CSRF header like the frontend."""
    clients: list[TestClient] = []

    def do(username: str = "ann", role: Role = Role.annotator) -> TestClient:
        name, password = make_user(username, role)
        c = _client(app)
        r = c.post("/api/auth/login", json={"username": name, "password": password})
        assert r.status_code == 200, r.text
        c.headers["X-CSRF-Token"] = c.cookies["backseat_csrf"]
        clients.append(c)
        return c

    yield do
    for c in clients:
        c.close()


@pytest.fixture
def admin(login):  # type: ignore[no-untyped-def]
    """An admin client with a new project of its own (``admin.project_id``)."""
    c = login("root", Role.admin)
    r = c.post("/api/projects", json={"name": "P"})
    assert r.status_code == 201, r.text
    c.project_id = r.json()["id"]
    return c
