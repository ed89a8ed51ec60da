from __future__ import annotations

from backend.models import Role


def test_login_sets_secure_httponly_session_and_csrf_cookies(client, make_user):
    make_user("ann")
    r = client.post("/api/auth/login", json={"username": "ann", "password": "correct horse"})
    assert r.status_code == 200
    assert r.json()["username"] == "ann"
    cookies = r.headers.get_list("set-cookie")
    session = next(c for c in cookies if c.startswith("backseat_session="))
    csrf = next(c for c in cookies if c.startswith("backseat_csrf="))
    assert "HttpOnly" in session and "Secure" in session and "samesite=strict" in session.lower()
    assert "HttpOnly" not in csrf  # the page must read it to echo it in a header
    assert client.get("/api/auth/me").json()["username"] == "ann"


def test_wrong_password_and_unknown_user_give_the_same_401(client, make_user):
    make_user("ann")
    wrong = client.post("/api/auth/login", json={"username": "ann", "password": "nope"})
    unknown = client.post("/api/auth/login", json={"username": "bob", "password": "nope"})
    assert wrong.status_code == unknown.status_code == 401
    assert wrong.json() == unknown.json()
    assert wrong.json()["error"]["code"] == "unauthorized"


def test_repeated_failures_lock_this_client_out_even_for_the_right_password(client, make_user, settings):
    make_user("ann")
    for _ in range(settings.login_max_failures):
        assert client.post("/api/auth/login", json={"username": "ann", "password": "x"}).status_code == 401
    r = client.post("/api/auth/login", json={"username": "ann", "password": "correct horse"})
    assert r.status_code == 429
    assert int(r.headers["Retry-After"]) > 0


def test_unsafe_request_without_csrf_header_is_refused(login):
    c = login("ann")
    token = c.headers.pop("X-CSRF-Token")
    r = c.post("/api/tokens", json={"name": "script"})
    assert r.status_code == 403 and r.json()["error"]["code"] == "csrf_failed"
    c.headers["X-CSRF-Token"] = "forged"
    assert c.post("/api/tokens", json={"name": "script"}).status_code == 403
    c.headers["X-CSRF-Token"] = token
    assert c.post("/api/tokens", json={"name": "script"}).status_code == 201


def test_logout_ends_the_session_server_side(login):
    c = login("ann")
    stolen = c.cookies["backseat_session"]
    assert c.post("/api/auth/logout").status_code == 204
    c.cookies.set("backseat_session", stolen, domain="testserver")
    r = c.get("/api/auth/me")
    assert r.status_code == 401


def test_api_token_works_without_cookies_and_stops_after_revocation(login, client):
    c = login("ann")
    created = c.post("/api/tokens", json={"name": "ci", "expires_in_days": 1}).json()
    assert created["token"].startswith("bst_")
    bearer = {"Authorization": f"Bearer {created['token']}"}
    assert client.get("/api/auth/me", headers=bearer).json()["username"] == "ann"
    # A bearer token needs no CSRF header (browsers never send it by themselves)...
    assert client.put("/api/me/settings", json={"settings": {"ci": 1}}, headers=bearer).status_code == 200
    listed = c.get("/api/tokens").json()["items"]
    assert all("token" not in item for item in listed)
    assert c.delete(f"/api/tokens/{created['id']}").status_code == 200
    r = client.get("/api/auth/me", headers=bearer)
    assert r.status_code == 401 and "revoked" in r.json()["error"]["message"]


def test_a_token_cannot_create_tokens_so_a_leaked_one_cannot_renew_itself(login, client):
    c = login("ann")
    created = c.post("/api/tokens", json={"name": "ci", "expires_in_days": 1}).json()
    bearer = {"Authorization": f"Bearer {created['token']}"}
    r = client.post("/api/tokens", json={"name": "successor"}, headers=bearer)
    assert r.status_code == 403 and "cannot create tokens" in r.json()["error"]["message"]
    assert [t["name"] for t in c.get("/api/tokens").json()["items"]] == ["ci"]  # nothing was made
    # the token still revokes itself (e.g. a script cleaning up after a leak)
    assert client.delete(f"/api/tokens/{created['id']}", headers=bearer).status_code == 200
    assert client.get("/api/auth/me", headers=bearer).status_code == 401
    # a logged-in session still creates them
    assert c.post("/api/tokens", json={"name": "new"}).status_code == 201


def test_expired_api_token_is_refused(login, client, db):
    from datetime import timedelta

    from backend.models import ApiToken, utcnow

    c = login("ann")
    created = c.post("/api/tokens", json={"name": "short"}).json()
    row = db.get(ApiToken, created["id"])
    row.expires_at = utcnow() - timedelta(minutes=1)
    db.commit()
    r = client.get("/api/auth/me", headers={"Authorization": f"Bearer {created['token']}"})
    assert r.status_code == 401


def test_tokens_are_stored_hashed(login, db):
    from sqlalchemy import select

    from backend.models import ApiToken

    c = login("ann")
    token = c.post("/api/tokens", json={"name": "x"}).json()["token"]
    stored = db.scalars(select(ApiToken.token_hash)).all()
    assert token not in stored and len(stored[0]) == 64


def test_roles_are_enforced(login):
    annotator = login("ann", Role.annotator)
    admin = login("root", Role.admin)
    r = annotator.get("/api/users")
    assert r.status_code == 403 and "admin" in r.json()["error"]["message"]
    assert [u["username"] for u in admin.get("/api/users").json()["items"]] == ["ann", "root"]
    r = admin.post("/api/users", json={"username": "vic", "password": "long enough", "role": "viewer"})
    assert r.status_code == 201 and r.json()["role"] == "viewer"


def test_validation_errors_name_the_field(login):
    admin = login("root", Role.admin)
    r = admin.post("/api/users", json={"username": "bad name!", "password": "short"})
    assert r.status_code == 422
    body = r.json()["error"]
    assert body["code"] == "validation_error"
    fields = {d["field"] for d in body["details"]}
    assert {"body.username", "body.password"} <= fields


def test_unauthenticated_requests_get_json_401(client):
    r = client.get("/api/projects")
    assert r.status_code == 401
    assert r.json()["error"]["message"].startswith("log in")


def test_unknown_api_path_is_a_json_404_not_the_spa(client):
    r = client.get("/api/nope")
    assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"


def test_ids_beyond_the_database_range_are_a_422_not_a_500(login):
    c = login("ann")
    r = c.delete("/api/tokens/9223372036854775808")
    assert r.status_code == 422 and r.json()["error"]["code"] == "validation_error"


def test_an_exhausted_connection_pool_is_a_503_with_retry_after(app, client):
    from sqlalchemy.exc import TimeoutError as PoolTimeout

    from backend.api import deps

    def busy():  # what SQLAlchemy raises when no pooled connection frees up in time
        raise PoolTimeout("QueuePool limit of size 5 overflow 10 reached")

    app.dependency_overrides[deps.get_db] = busy
    try:
        r = client.get("/api/auth/me", headers={"Authorization": "Bearer x"})
    finally:
        app.dependency_overrides.clear()
    assert r.status_code == 503 and r.headers["Retry-After"]
    assert r.json()["error"]["code"] == "database_unavailable"


def _token_of(c) -> dict[str, str]:  # type: ignore[no-untyped-def]
    created = c.post("/api/tokens", json={"name": "script"}).json()
    return {"Authorization": f"Bearer {created['token']}"}


def test_a_new_password_set_by_an_admin_revokes_the_users_tokens_and_sessions(login, client):
    ann = login("ann")
    bearer = _token_of(ann)
    admin = login("root", Role.admin)
    ann_id = ann.get("/api/auth/me").json()["id"]
    assert admin.patch(f"/api/users/{ann_id}", json={"password": "a brand new one"}).status_code == 200
    r = client.get("/api/auth/me", headers=bearer)
    assert r.status_code == 401 and "revoked" in r.json()["error"]["message"]
    assert ann.get("/api/auth/me").status_code == 401
    r = client.post("/api/auth/login", json={"username": "ann", "password": "a brand new one"})
    assert r.status_code == 200


def test_deactivating_revokes_tokens_so_reactivating_does_not_bring_them_back(login, client):
    ann = login("ann")
    bearer = _token_of(ann)
    admin = login("root", Role.admin)
    ann_id = ann.get("/api/auth/me").json()["id"]
    assert admin.patch(f"/api/users/{ann_id}", json={"is_active": False}).status_code == 200
    assert admin.patch(f"/api/users/{ann_id}", json={"is_active": True}).status_code == 200
    assert client.get("/api/auth/me", headers=bearer).status_code == 401
    assert ann.get("/api/auth/me").status_code == 401


def test_every_new_token_expires_within_the_maximum_lifetime(login, settings):
    from datetime import datetime, timedelta

    c = login("ann")
    r = c.post("/api/tokens", json={"name": "forever", "expires_in_days": None})
    assert r.status_code == 422 and r.json()["error"]["details"][0]["field"] == "body.expires_in_days"
    r = c.post("/api/tokens", json={"name": "long", "expires_in_days": settings.api_token_max_days + 1})
    assert r.status_code == 422
    assert r.json()["error"]["message"].startswith(
        "body.expires_in_days: must be more than 0 and at most 90 days"
    )
    r = c.post("/api/tokens", json={"name": "default"})
    assert r.status_code == 201
    expires = datetime.fromisoformat(r.json()["expires_at"])
    assert abs(expires - (datetime.now(expires.tzinfo) + timedelta(days=90))) < timedelta(minutes=5)
    assert c.post("/api/tokens", json={"name": "week", "expires_in_days": 7}).status_code == 201


def test_a_token_from_before_the_limit_expires_the_maximum_after_it_was_made(login, client, db):
    from datetime import timedelta

    from backend.models import ApiToken, utcnow

    c = login("ann")
    created = c.post("/api/tokens", json={"name": "old"}).json()
    row = db.get(ApiToken, created["id"])
    row.expires_at = None  # as tokens made with expires_in_days: null were stored
    row.created_at = utcnow() - timedelta(days=30)
    db.commit()
    bearer = {"Authorization": f"Bearer {created['token']}"}
    assert client.get("/api/auth/me", headers=bearer).status_code == 200
    row.created_at = utcnow() - timedelta(days=91)
    db.commit()
    assert client.get("/api/auth/me", headers=bearer).status_code == 401


def test_backseat_admin_reset_password_revokes_the_users_tokens(login, client, settings, monkeypatch):
    from typer.testing import CliRunner

    from backend.cli.admin import app as admin_cli
    from backend.core.config import get_settings
    from backend.db import get_engine

    bearer = _token_of(login("ann"))
    monkeypatch.setenv("BACKSEAT_DATABASE_URL", settings.database_url)
    monkeypatch.setenv("BACKSEAT_DATA_DIR", str(settings.data_dir))
    get_settings.cache_clear()
    get_engine.cache_clear()
    try:
        r = CliRunner().invoke(admin_cli, ["reset-password", "ann", "--password", "from the console"])
        assert r.exit_code == 0, r.output
    finally:
        get_engine().dispose()
        get_settings.cache_clear()
    assert client.get("/api/auth/me", headers=bearer).status_code == 401
