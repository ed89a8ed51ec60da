"""Fuzz the whole REST API from its own OpenAPI with schemathesis, as `schemathesis run
--checks all` does: every check (no 5xx; status codes, response schemas, content types and
headers as documented; schema-valid input accepted and schema-invalid input refused; missing
credentials refused; an undeclared method a 405 whose Allow lists the path's methods, and
OPTIONS' Allow the same as the OpenAPI; stateful checks over the API's links) in every phase
(the OpenAPI's examples, the coverage phase's boundary and method cases, generated requests,
stateful sequences). Runs in-process over ASGI against a real SQLite database seeded with a
project, users and a small drive, as an admin with a bearer token (so the CSRF check, tested
elsewhere, does not reject every case).

Operations are listed from the committed OpenAPI (a backend test keeps it equal to the app's),
so a new endpoint is fuzzed without anyone adding it here. The budget is
``BACKSEAT_FUZZ_EXAMPLES`` generated requests per operation and phase (3 here; the coverage
phase's cases do not depend on it; ``bench/fuzz_api.py`` runs a larger one).

``SCHEMA_CANNOT_SAY`` lists the only 422s a schema-valid request may get, each with why the
OpenAPI cannot state the rule (the database's contents, a rule across fields, an upload's
contents); every other 422 to schema-valid input is a failure: the OpenAPI must say what the
server enforces."""

from __future__ import annotations

import json
import os
import time

import pytest
import schemathesis
from schemathesis.config import SchemathesisConfig
from schemathesis.engine import events, from_schema

from backend.core.config import Settings
from backend.db import write_session
from backend.main import create_app
from backend.migrate import upgrade
from backend.models import Role
from backend.services import users
from backend.services.setup import seed_demo
from backend.storage import Storage
from tests.conftest import ROOT

OPENAPI = json.loads((ROOT / "frontend" / "src" / "api" / "openapi.json").read_text())
LABELS = {f"{method.upper()} {path}" for path, ops in OPENAPI["paths"].items() for method in ops}
# Logging out would end the fuzzer's own session; it has its own tests.
SKIP = {"POST /api/auth/logout"}
EXAMPLES = int(os.environ.get("BACKSEAT_FUZZ_EXAMPLES", "3"))

SCHEMA_CANNOT_SAY = {
    "POST /api/drives/{drive_id}/labels/import": "the drive must come from the authors' CSV format "
    "and the file must parse",
    "POST /api/projects/{project_id}/drives": "an upload's files must make a drive of its format "
    "(and its options fit that format)",
    "POST /api/projects/{project_id}/assignments": "k may not exceed the annotators given",
    "POST /api/projects/{project_id}/datasets": "the chosen drives must have labels",
    "POST /api/projects/{project_id}/rounds": "the chosen annotators and rounds must have labels",
    "POST /api/drives/{drive_id}/assignments": "the user must be a member of the drive's project",
    "POST /api/drives/{drive_id}/labels/edits": "a range must lie within the drive's frames",
    "POST /api/passes/{pass_id}/review": "a rejection must say what to fix (a comment that is not blank)",
    "POST /api/passes/{pass_id}/batches": "a sample's frame must lie within the drive's frames and "
    "its correction within the annotator's declared device range",
    "POST /api/jobs": "the snapshot must be ready",
    "POST /api/grids": "the snapshot must be ready",
    "POST /api/models/{model_id}/evaluations": "a track belongs to one simulator",
    "PATCH /api/projects/{project_id}/settings": "crop_top + crop_bottom must leave 5 % of the rows",
}


@pytest.fixture(scope="module")
def fuzz_app(tmp_path_factory):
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
        token, row = users.create_api_token(db, user=admin, name="fuzz", expires_in_days=1)
        # short drives: the same rows and routes, a fraction of the set-up; in this app's storage
        seed_demo(db, seconds=3.0, storage=Storage.from_settings(s))
        own = {"user_id": admin.id, "token_id": row.id}
    yield app, token, own
    app.state.engine.dispose()


def _config(token: str) -> SchemathesisConfig:
    accepted = '["2xx", "3xx", "401", "403", "404", "409", "422"]'
    operations = "\n".join(
        f'[[operations]]\ninclude-name = "{label}"\n'
        f"checks.positive_data_acceptance.expected-statuses = {accepted}\n"
        for label in sorted(SCHEMA_CANNOT_SAY)
    )
    skip = "\n".join(f'[[operations]]\ninclude-name = "{label}"\nenabled = false\n' for label in sorted(SKIP))
    return SchemathesisConfig.from_str(
        f"""
headers = {{ Authorization = "Bearer {token}" }}
seed = 23
[generation]
max-examples = {EXAMPLES}
deterministic = true
database = "none"
[checks]
enabled = true
{skip}
{operations}
"""
    )


def _response_text(recorder, case_id: str) -> str:  # type: ignore[no-untyped-def]
    interaction = recorder.interactions.get(case_id)
    response = getattr(interaction, "response", None)
    if response is None:
        return "(no response)"
    return f"{response.status_code} {response.content[:300]!r}"


def test_every_operation_passes_every_schemathesis_check(fuzz_app):
    app, token, own = fuzz_app
    # The fuzzer must not lock itself out: deactivating or re-passwording its own account and
    # revoking its own token are allowed, and would end every later request with a 401 (the
    # checks would then pass on refusals). Those requests go to another row instead.
    own_paths = {
        ("PATCH", f"/api/users/{own['user_id']}"): f"/api/users/{own['user_id'] + 1}",
        ("DELETE", f"/api/tokens/{own['token_id']}"): f"/api/tokens/{own['token_id'] + 1}",
    }

    async def not_itself(scope, receive, send):  # type: ignore[no-untyped-def]
        if scope["type"] == "http" and (scope["method"], scope["path"]) in own_paths:
            path = own_paths[scope["method"], scope["path"]]
            scope = {**scope, "path": path, "raw_path": path.encode()}
        await app(scope, receive, send)

    schema = schemathesis.openapi.from_asgi("/api/openapi.json", not_itself, config=_config(token))
    served = {op.ok().label for op in schema.get_all_operations()}
    assert served == LABELS - SKIP, "the committed OpenAPI and the served one differ"

    started = time.perf_counter()
    failures: dict[tuple[str, str], str] = {}
    errors: list[str] = []
    for event in from_schema(schema).execute():
        if isinstance(event, events.NonFatalError):
            errors.append(f"error in {event.label}: {event.value!r}"[:500])
        if isinstance(event, events.PhaseFinished):
            print(f"schemathesis {event.phase.name.value}: {time.perf_counter() - started:.0f} s")
        if not isinstance(event, events.ScenarioFinished):
            continue
        recorder = event.recorder
        for case_id, checks in recorder.checks.items():
            for check in checks:
                if check.failure_info is None:
                    continue
                failure = check.failure_info.failure
                case = recorder.cases[case_id].value
                key = (getattr(failure, "code", type(failure).__name__), failure.operation)
                failures.setdefault(
                    key,
                    f"{key[0]} {failure.title} ({event.phase.value})\n  {failure.message.strip()}\n"
                    f"  {case.as_curl_command()[:600]}\n  -> {check.failure_info.failure.operation}: "
                    f"{_response_text(recorder, case_id)}",
                )
    seconds = time.perf_counter() - started
    print(f"schemathesis: {len(LABELS - SKIP)} operations in {seconds:.0f} s")
    report = [failures[k] for k in sorted(failures)] + sorted(set(errors))
    assert not report, f"{len(report)} failures and errors:\n" + "\n\n".join(report)
    # the fuzzer was never locked out: its last requests were checked, not refused
    with write_session(app.state.engine) as db:
        assert users.user_for_api_token(db, token, settings=app.state.settings) is not None
