"""/api/health reports every component, and says which one is down."""

from __future__ import annotations

from fastapi.testclient import TestClient

from backend.core.config import Settings
from backend.main import create_app
from backend.migrate import upgrade
from tests.worker.conftest import wait_for


def test_health_is_ok_with_a_worker_and_degraded_without(tmp_path, start_worker):
    settings = Settings(
        env="test", data_dir=tmp_path / "var", database_url=f"sqlite:///{tmp_path / 'db.sqlite'}"
    )
    upgrade(settings.database_url)
    app = create_app(settings)
    with TestClient(app) as client:
        body = client.get("/api/health").json()
        assert body["status"] == "degraded"
        assert body["components"]["database"]["ok"] and body["components"]["storage"]["ok"]
        assert not body["components"]["workers"]["ok"]
        assert "no worker" in body["components"]["workers"]["detail"]

        start_worker(settings)
        body = wait_for(lambda: (b := client.get("/api/health").json())["status"] == "ok" and b, timeout=30)
        assert all(c["ok"] for c in body["components"].values())


def test_health_names_the_broken_database(tmp_path):
    settings = Settings(
        env="test",
        data_dir=tmp_path / "var",
        database_url="postgresql+psycopg://nobody@127.0.0.1:1/none",
    )
    with TestClient(create_app(settings)) as client:
        body = client.get("/api/health").json()
    assert body["status"] == "degraded"
    assert not body["components"]["database"]["ok"]
    assert "OperationalError" in body["components"]["database"]["detail"]
