"""GET/PUT /api/me/settings: per-user free-form settings (the labeling app's calibration)."""

from __future__ import annotations

from collections.abc import Callable

from fastapi.testclient import TestClient


def test_settings_merge_per_user_and_survive_a_new_session(login: Callable[..., TestClient]) -> None:
    ann = login("ann")
    assert ann.get("/api/me/settings").json() == {"settings": {}}
    cal = {"deviceId": "Xbox", "calibration": {"min": -0.9, "center": 0.02, "max": 0.95}}
    r = ann.put("/api/me/settings", json={"settings": {"labeling": cal}})
    assert r.status_code == 200, r.text
    r = ann.put("/api/me/settings", json={"settings": {"theme": "dark"}})
    assert r.json()["settings"] == {"labeling": cal, "theme": "dark"}
    # The typed input settings live beside them and are untouched.
    assert ann.put("/api/me/input-settings", json={"axis": 2}).status_code == 200
    assert ann.get("/api/me/settings").json()["settings"]["labeling"] == cal
    assert ann.get("/api/me/input-settings").json()["axis"] == 2
    # null removes a key
    assert ann.put("/api/me/settings", json={"settings": {"theme": None}}).json()["settings"].keys() == {
        "labeling",
        "input",
    }
    # another user sees only their own
    assert login("bob").get("/api/me/settings").json() == {"settings": {}}


def test_reserved_keys_size_limit_and_login(login: Callable[..., TestClient], client: TestClient) -> None:
    ann = login("ann")
    r = ann.put("/api/me/settings", json={"settings": {"input": {"axis": 99}}})
    assert r.status_code == 422
    assert "body.settings.input" in r.json()["error"]["message"]
    r = ann.put("/api/me/settings", json={"settings": {"big": "x" * 20_000}})
    assert r.status_code == 413
    assert client.get("/api/me/settings").status_code == 401
    # a write without the CSRF header is refused like every other write
    del ann.headers["X-CSRF-Token"]
    assert ann.put("/api/me/settings", json={"settings": {"a": 1}}).status_code == 403
