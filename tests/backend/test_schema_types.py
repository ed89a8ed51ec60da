"""The frontend's types (frontend/src/api/schema.d.ts) are what the repository's generator
(openapi-typescript, ``npm run gen:api``) makes from the OpenAPI the backend serves now: a
route or schema changed without regenerating them fails here, not in a browser."""

from __future__ import annotations

import subprocess
from pathlib import Path

from backend.cli.serve import openapi
from tests.conftest import ROOT, need

FRONTEND = ROOT / "frontend"
GENERATOR = FRONTEND / "node_modules" / ".bin" / "openapi-typescript"


def test_regenerating_the_typescript_types_gives_the_committed_file(tmp_path: Path) -> None:
    need(GENERATOR.is_file(), "frontend/node_modules is not installed (npm --prefix frontend ci)")
    spec, types = tmp_path / "openapi.json", tmp_path / "schema.d.ts"
    openapi(spec)  # what `backseat openapi` writes
    subprocess.run(
        [str(GENERATOR), str(spec), "-o", str(types)],
        cwd=FRONTEND,
        check=True,
        capture_output=True,
        timeout=120,
    )
    committed = (FRONTEND / "src" / "api" / "schema.d.ts").read_text()
    assert types.read_text() == committed, (
        "frontend/src/api/schema.d.ts is stale: run "
        "`.venv/bin/backseat openapi frontend/src/api/openapi.json` "
        "and `npm --prefix frontend run gen:api`"
    )
