"""Backend fixtures: a migrated database (SQLite and PostgreSQL), a settings object
pointing at a temporary data dir, the app, and logged-in clients."""

from __future__ import annotations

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


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """Each backend test runs on SQLite and on PostgreSQL, each with its own empty database."""
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'test.sqlite'}"
    else:
        url = request.getfixturevalue("postgres_url")
    upgrade(url)
    return url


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
