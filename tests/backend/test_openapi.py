"""The frontend's typed client is generated from frontend/src/api/openapi.json: it must
match what the backend really serves, or the client silently goes stale."""

from __future__ import annotations

import json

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
