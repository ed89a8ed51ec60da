"""Fuzz the whole REST API from its own OpenAPI with schemathesis: whatever the input, no
5xx, every status code documented for its operation, and no response that breaks the
documented schema, content type or headers; schema-invalid input is refused and every
route refuses a request without credentials. Runs in-process over ASGI against a real
SQLite database seeded with a project, users and a small drive, as an admin with a bearer
token (so the CSRF check, tested elsewhere, does not reject every case).

One pytest case per operation, listed from the committed OpenAPI (a backend test keeps it
equal to the app's), so a new endpoint is fuzzed without anyone adding it here. The budget
is ``BACKSEAT_FUZZ_EXAMPLES`` examples per operation (5 here, a few seconds in all;
``bench/fuzz_api.py`` runs a larger one).

Not checked: schemathesis' positive_data_acceptance. It expects every schema-valid input to
be accepted, but ids beyond the database's 64-bit range (the OpenAPI sets no maximum on path
ids) are a 422 by design, as are values the schema cannot express (steering_sign 2)."""

from __future__ import annotations

import json
import os

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from backend.core.config import Settings
from backend.db import write_session
from backend.main import create_app
from backend.migrate import upgrade
from backend.models import Role
from backend.services import users
from backend.services.setup import seed_demo
from tests.conftest import ROOT

OPENAPI = json.loads((ROOT / "frontend" / "src" / "api" / "openapi.json").read_text())
LABELS = [f"{method.upper()} {path}" for path, ops in OPENAPI["paths"].items() for method in ops]
# Logging out would end the fuzzer's own session; it has its own tests.
SKIP = {"POST /api/auth/logout"}
EXAMPLES = int(os.environ.get("BACKSEAT_FUZZ_EXAMPLES", "5"))


@pytest.fixture(scope="module")
def fuzz_target(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    s = Settings(
        env="test",
        data_dir=tmp / "var",
        database_url=f"sqlite:///{tmp / 'db.sqlite'}",
        storage_url=str(tmp / "storage"),
    )
    upgrade(s.database_url)
    app = create_app(s)
    with write_session(app.state.engine) as db:
        admin = users.create_user(db, username="fuzzer", password="long password", role=Role.admin)
        users.create_user(db, username="ann", password="long password", role=Role.annotator)
        token, _ = users.create_api_token(db, user=admin, name="fuzz", expires_in_days=1)
        seed_demo(db, seconds=3.0)  # short drives: the same rows and routes, a fraction of the set-up
    yield schemathesis.openapi.from_asgi("/api/openapi.json", app), {"Authorization": f"Bearer {token}"}
    app.state.engine.dispose()


@pytest.mark.parametrize("label", [label for label in LABELS if label not in SKIP])
def test_no_server_error_and_responses_match_their_schema(fuzz_target, label):
    from schemathesis.checks import not_a_server_error
    from schemathesis.specs.openapi import checks as openapi

    checks = [
        not_a_server_error,
        openapi.status_code_conformance,
        openapi.response_schema_conformance,
        openapi.content_type_conformance,
        openapi.response_headers_conformance,
        openapi.negative_data_rejection,
        openapi.ignored_auth,
        openapi.missing_required_header,
        openapi.unsupported_method,
    ]
    schema, auth = fuzz_target
    operation = schema.find_operation_by_label(label)
    assert operation is not None, f"{label} is in the committed OpenAPI but not served"

    @given(case=operation.as_strategy())
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        suppress_health_check=list(HealthCheck),
        derandomize=True,
        database=None,
    )
    def run(case):  # type: ignore[no-untyped-def]
        case.call_and_validate(headers=auth, checks=checks)

    run()
