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
