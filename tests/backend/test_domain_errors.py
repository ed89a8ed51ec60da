"""Domain errors are mapped once per edge: the API names a service's field ``body.<path>``
with the status of its kind, the CLI names it as its ``--option``; a field that is not an
argument (a file, a path id) reads the same everywhere."""

from __future__ import annotations

from backend.cli.errors import cli_message
from backend.domain_errors import Conflict, Invalid, NotFound, RateLimited, Unauthenticated
from backend.errors import api_error


def test_an_invalid_argument_is_a_422_naming_the_body_field_and_the_cli_option() -> None:
    e = Invalid("config.snapshot_id", "snapshot 9 is building", more=[("fps", "too high")])
    api = api_error(e)
    assert (api.status, api.code) == (422, "validation_error")
    assert api.message == "body.config.snapshot_id: snapshot 9 is building; body.fps: too high"
    assert [d["field"] for d in api.details] == ["body.config.snapshot_id", "body.fps"]
    assert cli_message(e) == "--snapshot-id: snapshot 9 is building; --fps: too high"
    assert api_error(e, prefix="query.").details[0]["field"] == "query.config.snapshot_id"


def test_an_exact_field_reads_the_same_at_every_edge() -> None:
    e = Invalid("drive_id", "it has 1 frames", code="not_simulated", exact=True, summary="drive 3 cannot")
    api = api_error(e)
    assert (api.status, api.code, api.message) == (422, "not_simulated", "drive 3 cannot")
    assert api.details == [{"field": "drive_id", "message": "it has 1 frames"}]
    assert cli_message(e) == "drive 3 cannot"


def test_each_kind_has_its_status_and_headers() -> None:
    assert api_error(NotFound("drive 7 not found")).status == 404
    assert api_error(NotFound("drive 7 not found")).details == []
    assert api_error(Conflict("already done", code="pass_approved")).code == "pass_approved"
    assert api_error(Conflict("already done")).status == 409
    limited = api_error(RateLimited("too many failed logins", retry_after_s=30))
    assert (limited.status, limited.headers) == (429, {"Retry-After": "30"})
    token = api_error(Unauthenticated("revoked", token=True))
    assert (token.status, token.headers) == (401, {"WWW-Authenticate": "Bearer"})
