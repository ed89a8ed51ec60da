"""The frontend's typed client is generated from frontend/src/api/openapi.json: it must
match what the backend really serves, or the client silently goes stale."""

from __future__ import annotations

import json

import pytest

from backend.models import Role
from tests.conftest import ROOT


def test_committed_openapi_matches_the_backend(app):
    committed = json.loads((ROOT / "frontend" / "src" / "api" / "openapi.json").read_text())
    assert committed == json.loads(json.dumps(app.openapi())), (
        "frontend/src/api/openapi.json is stale: run `backseat openapi frontend/src/api/openapi.json` "
        "and `npm --prefix frontend run gen:api`"
    )


def test_operation_ids_are_stable_and_unique(app):
    ids = [op["operationId"] for path in app.openapi()["paths"].values() for op in path.values()]
    assert len(ids) == len(set(ids))
    assert "auth-login" in ids and "health-health" in ids


def test_errors_are_documented_with_the_shared_body(app):
    login = app.openapi()["paths"]["/api/auth/login"]["post"]["responses"]
    assert login["422"]["content"]["application/json"]["schema"]["$ref"].endswith("/ErrorResponse")


HTTP_METHODS = ["GET", "PUT", "POST", "DELETE", "PATCH", "OPTIONS"]


def test_a_method_a_path_does_not_take_is_a_405_whose_allow_lists_every_method_it_does(app, client):
    # e.g. PUT /api/jobs was "Allow: POST" (the first route with the path) though GET is served too
    r = client.put("/api/jobs")
    assert r.status_code == 405 and r.headers["Allow"] == "GET, POST"
    assert r.json()["error"]["code"] == "method_not_allowed"
    assert "GET, POST" in r.json()["error"]["message"]
    for path, ops in app.openapi()["paths"].items():
        declared = {m.upper() for m in ops}
        url = path.replace("{", "").replace("}", "")  # /api/drives/drive_id: the path, not a row
        url = "/".join(
            "1" if part.endswith("_id") or part in ("chunk", "index", "trial") else part
            for part in url.split("/")
        )
        for method in sorted(set(HTTP_METHODS) - declared):
            # no credentials: the method is refused before anyone is asked to log in
            r = client.request(method, url, content=b"{}" if method != "OPTIONS" else None)
            assert r.status_code == 405, (method, url, r.status_code, r.text)
            assert set(r.headers["Allow"].split(", ")) == declared, (method, url, r.headers["Allow"])


def test_405_and_the_api_404_are_documented(app):
    description = app.openapi()["info"]["description"]
    assert "**405**" in description and "Allow" in description and "**404**" in description


def test_nothing_under_api_reaches_the_web_app(tmp_path, settings):
    from fastapi.testclient import TestClient

    from backend.main import create_app

    dist = tmp_path / "dist"
    dist.mkdir()
    (dist / "index.html").write_text("<!doctype html><title>Backseat</title>")
    web = create_app(settings.model_copy(update={"frontend_dir": dist}))
    with TestClient(web) as c:
        assert c.get("/drives/3").text.startswith("<!doctype html>")  # the web app's own routes
        # GET on a POST-only route was the web app's 404; now the API's 405
        for path in ("/api/auth/login", "/api/auth/logout"):
            r = c.get(path)
            assert r.status_code == 405 and r.headers["Allow"] == "POST", (path, r.text)
        for path in ("/api", "/api/", "/api/nope", "/api/auth/login/extra", "/api/index.html"):
            r = c.get(path)
            assert r.status_code == 404 and r.json()["error"]["code"] == "not_found", (path, r.text)
            assert path.rstrip("/") in r.json()["error"]["message"]
    web.state.engine.dispose()


def _integers(node, where, comps, seen=frozenset()):  # type: ignore[no-untyped-def]
    """(where, schema) of every integer schema under ``node``, following $refs."""
    if not isinstance(node, dict):
        return
    if "$ref" in node:
        name = node["$ref"].rsplit("/", 1)[1]
        if name not in seen:
            yield from _integers(comps[name], name, comps, seen | {name})
        return
    if node.get("type") == "integer":
        yield where, node
    for key, child in node.items():
        for item in child if isinstance(child, list) else [child]:
            yield from _integers(item, f"{where}.{key}", comps, seen)


def test_every_integer_a_request_takes_is_bounded_as_the_database_stores_it(app):
    # ids were unbounded in the OpenAPI: /api/projects/2**70/team was schema-valid and a 422
    doc = app.openapi()
    comps = doc["components"]["schemas"]
    found = []
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            for p in op.get("parameters", []):
                found += _integers(p["schema"], f"{method.upper()} {path} {p['name']}", comps)
            for media in op.get("requestBody", {}).get("content", {}).values():
                found += _integers(media["schema"], f"{method.upper()} {path} body", comps)
    assert len(found) > 50
    loose = [
        where
        for where, s in found
        if not (
            isinstance(s.get("minimum"), int)
            and isinstance(s.get("maximum"), int)
            and -(2**63) <= s["minimum"] <= s["maximum"] <= 2**63 - 1
        )
    ]
    # Not yet: steering_sign (1 or -1) of the upload forms, built from the import options'
    # registry (backend/importers/options.py); any other value is a 422 naming the field.
    loose = [where for where in loose if not where.endswith("properties.steering_sign")]
    assert not loose, f"integers without exact int64 bounds: {loose}"
    drive_id = doc["paths"]["/api/drives/{drive_id}"]["get"]["parameters"][0]["schema"]
    assert (drive_id["minimum"], drive_id["maximum"]) == (1, 2**63 - 1)


def test_track_is_an_enum_and_the_token_lifetime_states_the_servers_maximum(app, settings):
    from backseat.sim.tracks import track_names

    comps = app.openapi()["components"]["schemas"]
    assert comps["EvalSpec"]["properties"]["track"]["enum"] == [*track_names(), "carracing"]
    lifetime = comps["ApiTokenCreate"]["properties"]["expires_in_days"]
    assert lifetime["maximum"] == settings.api_token_max_days


def test_booleans_numbers_and_integers_are_not_converted_into_each_other(login, make_user):
    from pydantic import ValidationError

    from backend.schemas.labels import LabelEditCreate

    # `end: false` was taken for frame 0 (201)
    with pytest.raises(ValidationError) as refused:
        LabelEditCreate.model_validate({"kind": "revert", "start": 0, "end": False})
    assert refused.value.errors()[0]["loc"] == ("end",)
    assert "must be an integer, not false" in str(refused.value)
    assert LabelEditCreate.model_validate({"kind": "revert", "start": 0, "end": 3.0}).end == 3  # JSON's 3.0
    admin = login("root", Role.admin)
    make_user("bob")
    bob = next(u for u in admin.get("/api/users").json()["items"] if u["username"] == "bob")
    for body, field in (
        ({"is_active": 0}, "body.is_active"),  # was taken for false: deactivated the account
        ({"is_active": "yes"}, "body.is_active"),
    ):
        r = admin.patch(f"/api/users/{bob['id']}", json=body)
        assert r.status_code == 422 and r.json()["error"]["details"][0]["field"] == field, r.text
    r = admin.post("/api/tokens", json={"name": "t", "expires_in_days": True})
    assert r.status_code == 422 and "must be a number, not true" in r.text
    assert admin.patch(f"/api/users/{bob['id']}", json={"is_active": False}).json()["is_active"] is False
