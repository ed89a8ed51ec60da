"""Passwords, session cookies and API tokens never reach the logs, at any level, through a
login, a failed login, a token's creation and its use."""

from __future__ import annotations

import logging

from fastapi.testclient import TestClient

from backend.core.config import Settings
from backend.db import write_session
from backend.main import create_app
from backend.migrate import upgrade
from backend.services import users


def test_no_secret_is_logged(tmp_path, caplog):
    s = Settings(
        env="test",
        data_dir=tmp_path / "var",
        database_url=f"sqlite:///{tmp_path / 'db.sqlite'}",
        log_level="DEBUG",
    )
    upgrade(s.database_url)
    app = create_app(s)
    password = "hunter2-correct-horse"
    with write_session(app.state.engine) as db:
        users.create_user(db, username="ann", password=password)
    caplog.set_level(logging.DEBUG)
    with TestClient(app, base_url="https://testserver") as c:
        c.post("/api/auth/login", json={"username": "ann", "password": "wrong-" + password})
        c.post("/api/auth/login", json={"username": "ann", "password": password})
        cookie, csrf = c.cookies["backseat_session"], c.cookies["backseat_csrf"]
        token = c.post("/api/tokens", json={"name": "t"}, headers={"X-CSRF-Token": csrf}).json()["token"]
        c.get("/api/auth/me", headers={"Authorization": f"Bearer {token}"})
    logged = "\n".join(r.getMessage() + " " + str(r.args) for r in caplog.records)
    assert caplog.records, "nothing was logged: the test would prove nothing"
    for secret in (password, cookie, csrf, token):
        assert secret not in logged
    app.state.engine.dispose()
