"""/api/health reports every component, and says which one is down."""

from __future__ import annotations

from fastapi.testclient import TestClient

from backend.core.config import Settings
from backend.db import write_session
from backend.main import create_app
from backend.migrate import upgrade
from backend.services import users
from tests.conftest import wait_until


def _token(app) -> dict[str, str]:
    with write_session(app.state.engine) as db:
        user = users.create_user(db, username="ops", password="long password")
        token, _ = users.create_api_token(db, user=user, name="health", expires_in_days=1)
    return {"Authorization": f"Bearer {token}"}


def test_health_is_ok_with_a_worker_and_degraded_without(tmp_path, start_worker):
    settings = Settings(
        env="test", data_dir=tmp_path / "var", database_url=f"sqlite:///{tmp_path / 'db.sqlite'}"
    )
    upgrade(settings.database_url)
    app = create_app(settings)
    auth = _token(app)
    with TestClient(app) as client:
        anonymous = client.get("/api/health").json()
        assert anonymous["status"] == "degraded" and not anonymous["components"]["workers"]["ok"]
        assert all(c["detail"] == "" for c in anonymous["components"].values())  # no hosts/paths leak
        body = client.get("/api/health", headers=auth).json()
        assert body["status"] == "degraded"
        assert body["components"]["database"]["ok"] and body["components"]["storage"]["ok"]
        assert not body["components"]["workers"]["ok"]
        assert "no worker" in body["components"]["workers"]["detail"]

        start_worker(settings)
        body = wait_until(
            lambda: (b := client.get("/api/health", headers=auth).json())["status"] == "ok" and b, timeout=30
        )
        assert all(c["ok"] for c in body["components"].values())


def test_health_names_the_broken_database(tmp_path):
    settings = Settings(
        env="test",
        data_dir=tmp_path / "var",
        database_url="postgresql+psycopg://nobody@127.0.0.1:1/none",
    )
    with TestClient(create_app(settings)) as client:
        body = client.get("/api/health", headers={"Authorization": "Bearer nope"}).json()
    assert body["status"] == "degraded"
    assert not body["components"]["database"]["ok"]
    # Not logged in (the token cannot even be checked), so the reason stays hidden.
    assert body["components"]["database"]["detail"] == ""
